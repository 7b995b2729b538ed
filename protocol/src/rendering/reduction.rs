//! Which 3D volume of a higher-dimensional dataset a frame shows: per axis
//! of the data, whether it is the volume's x, y or z, fixed at a value (a
//! slice), or integrated over `[0, 1]` (a marginal). The render ranks
//! reduce the grid exactly (sparse-grid's `nd::reduce`); this is only what
//! travels, and what the relay checks against the dataset's dimension.
//!
//! In JSON and TOML it is one entry per axis: `["x", "y", "z", 0.25,
//! "marginal"]`.

use serde::{Deserialize, Serialize};

/// The most axes a dataset may have (sparse-grid's `nd::MAX_DIM`).
pub const MAX_AXES: usize = 10;

/// What one axis of the data becomes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AxisUse {
    /// Fixed at this coordinate in `[0, 1]`.
    Slice(f64),
    Named(AxisName),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AxisName {
    X,
    Y,
    Z,
    /// Integrated over `[0, 1]`.
    Marginal,
}

/// One [`AxisUse`] per axis of the data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Reduction {
    pub axes: Vec<AxisUse>,
}

impl Reduction {
    /// The first three axes as x, y and z and every other fixed at `at`.
    pub fn first_three(dimensions: usize, at: f64) -> Self {
        let axes = (0..dimensions)
            .map(|k| match k {
                0 => AxisUse::Named(AxisName::X),
                1 => AxisUse::Named(AxisName::Y),
                2 => AxisUse::Named(AxisName::Z),
                _ => AxisUse::Slice(at),
            })
            .collect();
        Self { axes }
    }

    /// Why this reduction is not one of a dataset of `dimensions` axes,
    /// naming the axis.
    pub fn validate(&self, dimensions: usize) -> Result<(), String> {
        if self.axes.len() != dimensions {
            return Err(format!(
                "reduction names {} axes but the data have {dimensions}",
                self.axes.len()
            ));
        }
        let mut volume: [Option<usize>; 3] = [None; 3];
        for (axis, use_) in self.axes.iter().enumerate() {
            let slot = match *use_ {
                AxisUse::Named(AxisName::X) => 0,
                AxisUse::Named(AxisName::Y) => 1,
                AxisUse::Named(AxisName::Z) => 2,
                AxisUse::Named(AxisName::Marginal) => continue,
                AxisUse::Slice(value) if (0.0..=1.0).contains(&value) => continue,
                AxisUse::Slice(value) => {
                    return Err(format!(
                        "reduction: axis {axis} is fixed at {value}, not a number in [0, 1]"
                    ))
                }
            };
            if let Some(first) = volume[slot] {
                return Err(format!(
                    "reduction: axes {first} and {axis} are both the volume's {}",
                    ["x", "y", "z"][slot]
                ));
            }
            volume[slot] = Some(axis);
        }
        match volume.iter().position(Option::is_none) {
            Some(missing) => Err(format!(
                "reduction: no axis is the volume's {}: three axes must be x, y and z",
                ["x", "y", "z"][missing]
            )),
            None => Ok(()),
        }
    }

    /// Which axes are the volume's x, y and z (of a valid reduction).
    pub fn volume_axes(&self) -> [Option<usize>; 3] {
        let find = |name| (self.axes.iter()).position(|a| *a == AxisUse::Named(name));
        [find(AxisName::X), find(AxisName::Y), find(AxisName::Z)]
    }

    /// In words, for status lines: `x y z t=0.25 ∫` style, one entry per
    /// axis.
    pub fn describe(&self) -> String {
        let words: Vec<String> = (self.axes.iter())
            .map(|a| match a {
                AxisUse::Named(AxisName::X) => "x".into(),
                AxisUse::Named(AxisName::Y) => "y".into(),
                AxisUse::Named(AxisName::Z) => "z".into(),
                AxisUse::Named(AxisName::Marginal) => "∫".into(),
                AxisUse::Slice(v) => format!("{v:.3}"),
            })
            .collect();
        words.join(" ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reductions_read_and_write_as_one_entry_per_axis() {
        let text = r#"["z",0.25,"x","marginal","y"]"#;
        let reduction: Reduction = serde_json::from_str(text).unwrap();
        assert_eq!(serde_json::to_string(&reduction).unwrap(), text);
        assert_eq!(reduction.validate(5), Ok(()));
        assert_eq!(reduction.volume_axes(), [Some(2), Some(4), Some(0)]);
        assert_eq!(reduction.describe(), "z 0.250 x ∫ y");
        assert_eq!(Reduction::first_three(4, 0.5).validate(4), Ok(()));
        assert!(serde_json::from_str::<Reduction>(r#"["x","y","w"]"#).is_err());
        assert!(serde_json::from_str::<Reduction>(r#"{"x":1}"#).is_err());
    }

    #[test]
    fn bad_reductions_name_the_axis() {
        let parse = |text: &str| serde_json::from_str::<Reduction>(text).unwrap();
        let cases = [
            (r#"["x","y","z",0.5]"#, 5, "4 axes but the data have 5"),
            (
                r#"["x","x","z",0.5]"#,
                4,
                "axes 0 and 1 are both the volume's x",
            ),
            (r#"["x","y",0.5,0.5]"#, 4, "no axis is the volume's z"),
            (r#"["x","y","z",1.5]"#, 4, "axis 3 is fixed at 1.5"),
            (r#"["x","y","z",-1e-300]"#, 4, "axis 3 is fixed at"),
        ];
        for (text, dimensions, words) in cases {
            let error = parse(text).validate(dimensions).unwrap_err();
            assert!(error.contains(words), "{text}: {error}");
        }
        let nan = Reduction {
            axes: vec![
                AxisUse::Named(AxisName::X),
                AxisUse::Named(AxisName::Y),
                AxisUse::Named(AxisName::Z),
                AxisUse::Slice(f64::NAN),
            ],
        };
        assert!(nan
            .validate(4)
            .unwrap_err()
            .contains("axis 3 is fixed at NaN"));
        let three = |text: &str| crate::Rendering {
            reduction: Some(parse(text)),
            ..Default::default()
        };
        assert_eq!(three(r#"["x","y","z"]"#).validate_for(3), Ok(()));
        let error = three(r#"["z","y","x"]"#).validate_for(3).unwrap_err();
        assert!(
            error.contains("three axes are drawn as they are"),
            "{error}"
        );
    }
}
