//! Data of more than three axes: the wire's [`protocol::Reduction`] turned
//! into sparse-grid's, and the exact 3D grid it gives.

use anyhow::{anyhow, Result};
use protocol::rendering::{AxisName, AxisUse};
use sparse_grid::nd::{Axis, NdGrid, Reduction};
use sparse_grid::Grid;

/// The reduction asked for, or the default one: the first three axes as
/// x, y and z, every other fixed at 0.5.
pub fn or_default(
    reduction: Option<&protocol::Reduction>,
    dimensions: usize,
) -> protocol::Reduction {
    reduction
        .cloned()
        .unwrap_or_else(|| protocol::Reduction::first_three(dimensions, 0.5))
}

/// The 3D grid of `many` under `reduction` (or the default one), refused
/// by name where it does not fit the data.
pub fn reduce(many: &NdGrid, reduction: Option<&protocol::Reduction>) -> Result<Grid> {
    let wire = or_default(reduction, many.dim());
    wire.validate(many.dim())
        .map_err(|e| anyhow!("invalid rendering: {e}"))?;
    let axes = (wire.axes.iter())
        .map(|a| match *a {
            AxisUse::Named(AxisName::X) => Axis::X,
            AxisUse::Named(AxisName::Y) => Axis::Y,
            AxisUse::Named(AxisName::Z) => Axis::Z,
            AxisUse::Named(AxisName::Marginal) => Axis::Marginal,
            AxisUse::Slice(value) => Axis::Slice(value),
        })
        .collect();
    let reduction = Reduction::new(axes).map_err(|e| anyhow!("invalid rendering: {e}"))?;
    Ok(many.reduce(&reduction)?)
}

#[cfg(test)]
mod tests {
    use crate::scene::Scene;

    const SPACE_TIME: &str = r#"
        function = "moving_gaussian"
        dimensions = 5
        level = 4
        basis = "linearBoundary"
        reduction = ["x", "y", "z", 0.25, "marginal"]
    "#;

    #[test]
    fn a_new_reduction_rebuilds_the_grid_as_a_fresh_model_of_it_would() {
        let scene = Scene::from_bytes(SPACE_TIME.as_bytes()).unwrap();
        let mut model = scene.build_model().unwrap();
        let (many, _) = model.sparse().unwrap().many.clone().unwrap();
        assert_eq!(many.dim(), 5);
        assert_eq!(model.facts(String::new()).dimensions, 5);
        let points = [[0.5, 0.75, 0.4], [0.1, 0.2, 0.3], [0.5, 0.5, 0.5]];
        let before: Vec<f64> = points.iter().map(|&x| model.evaluate(x)).collect();
        // The same reduction again: nothing rebuilt.
        model.prepare(&scene.rendering(), &scene.view).unwrap();
        assert!(std::ptr::eq(
            model.sparse().unwrap().many.as_ref().unwrap().0.as_ref(),
            many.as_ref()
        ));
        for (x, v) in points.iter().zip(&before) {
            assert_eq!(model.evaluate(*x), *v);
        }
        let later: protocol::Reduction =
            serde_json::from_str(r#"["z", 0.75, "x", 0.0, "y"]"#).unwrap();
        let rendering = protocol::Rendering {
            reduction: Some(later.clone()),
            ..scene.rendering()
        };
        model.prepare(&rendering, &scene.view).unwrap();
        let direct = super::reduce(&many, Some(&later)).unwrap();
        let fresh = Scene {
            reduction: Some(later),
            ..scene.clone()
        }
        .build_model()
        .unwrap();
        for x in points {
            assert_eq!(model.evaluate(x), direct.evaluate(x));
            assert_eq!(fresh.evaluate(x), direct.evaluate(x));
        }
        assert!(points
            .iter()
            .zip(&before)
            .any(|(&x, &v)| model.evaluate(x) != v));
        // Absent: the first three axes, the others at 0.5.
        model
            .prepare(
                &protocol::Rendering {
                    reduction: None,
                    ..rendering
                },
                &scene.view,
            )
            .unwrap();
        let default = serde_json::from_str(r#"["x","y","z",0.5,0.5]"#).unwrap();
        let direct = super::reduce(&many, Some(&default)).unwrap();
        assert_eq!(model.evaluate(points[0]), direct.evaluate(points[0]));
    }

    #[test]
    fn scenes_of_more_axes_are_refused_by_name() {
        let with = |edit: &str| -> String {
            let scene = format!("{SPACE_TIME}\n{edit}");
            Scene::from_bytes(scene.as_bytes())
                .and_then(|s| s.build_model())
                .map(|_| String::new())
                .unwrap_or_else(|e| format!("{e:#}"))
        };
        let replaced = |from: &str, to: &str| -> String {
            let scene = SPACE_TIME.replace(from, to);
            assert_ne!(scene, SPACE_TIME, "the case edits the scene");
            Scene::from_bytes(scene.as_bytes())
                .and_then(|s| s.build_model())
                .map(|_| String::new())
                .unwrap_or_else(|e| format!("{e:#}"))
        };
        assert!(with("").is_empty());
        let cases = [
            (
                replaced("dimensions = 5", "dimensions = 11"),
                "dimension 11",
            ),
            (
                replaced("dimensions = 5", "dimensions = 3"),
                "unknown function \"moving_gaussian\"",
            ),
            (
                replaced("\"marginal\"]", "\"marginal\", 0.5]"),
                "6 axes but the data have 5",
            ),
            (replaced("0.25", "1.25"), "axis 3 is fixed at 1.25"),
            (replaced("\"z\", 0.25", "\"x\", 0.25"), "axes 0 and 2"),
            (
                replaced("\"z\", 0.25", "nan, 0.25"),
                "not a number in [0, 1]",
            ),
        ];
        for (error, words) in cases {
            assert!(error.contains(words), "{words:?} not in {error:?}");
        }
        let four = SPACE_TIME.replace("dimensions = 5", "dimensions = 3");
        let four = four.replace("moving_gaussian", "genz_gaussian");
        let error = with_scene(&four);
        assert!(
            error.contains("three axes are drawn as they are"),
            "{error}"
        );
    }

    fn with_scene(text: &str) -> String {
        Scene::from_bytes(text.as_bytes())
            .and_then(|s| s.build_model())
            .map(|_| String::new())
            .unwrap_or_else(|e| format!("{e:#}"))
    }
}
