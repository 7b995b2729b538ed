//! `render-node balance`: min/max rank work (the paper's Fig. 9 quantity)
//! for every selection function and rank count, on synthetic cost maps and
//! on the per-ray cost of a real render of a scene.

use crate::order_report::{cost_map, COST_MAPS};
use crate::render::{default_threads, render_frame};
use crate::scene::Scene;
use anyhow::{Context, Result};
use protocol::order::{load_balance, rank_work, PixelOrder, Selector, Slots};
use std::io::Write;
use std::ops::RangeInclusive;
use std::path::Path;

/// The balance goal of the default selector on a real scene (issue 5).
pub const GOAL: f64 = 0.98;

/// One cost map: a name and one cost per pixel, row-major.
pub struct CostMap {
    pub name: String,
    pub cost: Vec<f64>,
}

/// The synthetic maps plus the per-ray cost of rendering `scene` at
/// `width x height` (basis evaluations, a deterministic count).
pub fn cost_maps(scene: &Scene, width: u32, height: u32) -> Result<Vec<CostMap>> {
    let mut maps: Vec<CostMap> = COST_MAPS
        .iter()
        .map(|name| CostMap {
            name: name.to_string(),
            cost: cost_map(name, width, height).expect("a listed cost map"),
        })
        .collect();
    let mut view = scene.view;
    (view.width, view.height) = (width, height);
    let frame = render_frame(
        &scene.build_model()?,
        &scene.shading,
        &view,
        default_threads(),
    )?;
    maps.push(CostMap {
        name: "scene".into(),
        cost: frame.cost.iter().map(|&c| c as f64).collect(),
    });
    Ok(maps)
}

/// One row of the table: the balance of one selector, map and rank count.
pub struct Row<'a> {
    pub ranks: u32,
    pub map: &'a str,
    pub selector: Selector,
    pub balance: f64,
}

pub fn table<'a>(
    order: &PixelOrder,
    maps: &'a [CostMap],
    ranks: RangeInclusive<u32>,
) -> Vec<Row<'a>> {
    let mut rows = Vec::new();
    for n in ranks {
        for selector in Selector::ALL {
            let slots = Slots::with_order(order, n, selector);
            for map in maps {
                rows.push(Row {
                    ranks: n,
                    map: &map.name,
                    selector,
                    balance: load_balance(&rank_work(&slots, order, &map.cost)),
                });
            }
        }
    }
    rows
}

pub fn write_csv(rows: &[Row], path: &Path) -> Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut out = std::io::BufWriter::new(file);
    writeln!(out, "ranks,cost_map,selector,balance")?;
    for row in rows {
        writeln!(
            out,
            "{},{},{},{:.6}",
            row.ranks,
            row.map,
            row.selector.name(),
            row.balance
        )?;
    }
    out.flush()
        .with_context(|| format!("writing {}", path.display()))
}

/// Per map and selector: the worst balance, where, and how many rank
/// counts fall below [`GOAL`].
pub fn print_summary(rows: &[Row], maps: &[CostMap]) {
    println!("cost map   selector   worst min/max  at n   n below {GOAL}");
    for map in maps {
        for selector in Selector::ALL {
            let mine = || {
                rows.iter()
                    .filter(|r| r.map == map.name && r.selector == selector)
            };
            let Some(worst) = mine().min_by(|a, b| a.balance.total_cmp(&b.balance)) else {
                continue;
            };
            let below: Vec<String> = mine()
                .filter(|r| r.balance < GOAL)
                .map(|r| r.ranks.to_string())
                .collect();
            let below = match below.len() {
                0 => "none".to_string(),
                1..=8 => below.join(" "),
                k => format!("{k} of them"),
            };
            println!(
                "{:<10} {:<10} {:>13.4} {:>5}   {below}",
                map.name,
                selector.name(),
                worst.balance,
                worst.ranks
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The built-in scene's real per-ray cost at 256 x 256.
    fn scene_cost() -> Vec<f64> {
        let scene = Scene::default();
        let grid = scene.build_model().unwrap();
        let mut view = scene.view;
        (view.width, view.height) = (256, 256);
        let frame = render_frame(&grid, &scene.shading, &view, 2).unwrap();
        frame.cost.iter().map(|&c| c as f64).collect()
    }

    #[test]
    fn the_default_selector_balances_a_real_scene_where_const_clusters() {
        let cost = scene_cost();
        let order = PixelOrder::new(256, 256);
        let balance = |n, selector| {
            load_balance(&rank_work(
                &Slots::with_order(&order, n, selector),
                &order,
                &cost,
            ))
        };
        for n in 2..=64 {
            let b = balance(n, Selector::default());
            assert!(b >= GOAL, "n = {n}: min/max {b:.4}");
        }
        assert!(balance(64, Selector::Const) < 0.1);
    }
}
