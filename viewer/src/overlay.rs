//! The context drawn over a frame: the world box's 12 edges and an
//! orientation triad (X red, Y green, Z blue, labelled; R, A and S for
//! data in an anatomical space; for data of more axes, the data axes the
//! frame's reduction shows as x, y and z) in the image's bottom-left corner. Both come from the camera of the frame on screen
//! (not from a view the user has just asked for, which is not shown yet),
//! through `protocol::camera::projection`, the inverse of the mapping the
//! render ranks build their rays with, so an outline lies on the rays of
//! the pixels it crosses. They are painted with egui's painter over the
//! image and never touch the pixels, the texture or saved files.

use eframe::egui;
use glam::{DVec2, DVec3};
use protocol::camera::projection::Projection;
use protocol::scene_file::WorldBox;
use protocol::View;

/// The outline's colour: light grey, partly transparent, visible on dark
/// and light images alike.
const OUTLINE: egui::Color32 = egui::Color32::from_rgba_premultiplied(200, 200, 200, 190);

/// The triad's axes: world direction, colour.
const AXES: [(DVec3, egui::Color32); 3] = [
    (DVec3::X, egui::Color32::from_rgb(235, 70, 60)),
    (DVec3::Y, egui::Color32::from_rgb(70, 200, 80)),
    (DVec3::Z, egui::Color32::from_rgb(80, 130, 255)),
];

/// The triad's labels: `X`, `Y`, `Z`, or for data in an anatomical space
/// where the axes point (`"RAS"`: R, A, S); for data of more than three
/// axes (`dimensions`), the data axes that `reduction` (the shown frame's;
/// absent: the first three) makes the volume's x, y and z, named as the
/// Dimensions section names them ("axis 3").
pub fn axis_labels(
    anatomical: Option<&str>,
    dimensions: u32,
    reduction: Option<&protocol::Reduction>,
) -> [String; 3] {
    if dimensions > 3 {
        let shown = reduction.map_or([Some(0), Some(1), Some(2)], |r| r.volume_axes());
        if let [Some(x), Some(y), Some(z)] = shown {
            return [x, y, z].map(crate::dimensions::axis_label);
        }
    }
    let letters: Vec<char> = anatomical.map_or(Vec::new(), |axes| axes.chars().collect());
    match letters.as_slice() {
        &[x, y, z] => [x, y, z].map(String::from),
        _ => ["X", "Y", "Z"].map(String::from),
    }
}

/// How far in front of a pinhole eye an edge is cut, in box diagonals:
/// a point nearer than this projects too far out to draw, and one behind
/// the eye would land mirrored on the other side of the image.
const NEAR: f64 = 1e-6;

/// The segments of the box outline in image pixels (continuous, origin at
/// the image's top-left corner), each cut at the near plane and to the
/// image. Empty for a view without a sound camera.
pub fn box_segments(view: &View, world: &WorldBox) -> Vec<[DVec2; 2]> {
    box_edges(view, world)
        .into_iter()
        .map(|e| e.segment)
        .collect()
}

/// An edge of the box outline as drawn: its segment in image pixels, and
/// whether it is a back edge, both faces it joins turned away from the eye,
/// so that whatever the box holds lies between it and the eye where the
/// picture shows something. Front edges and the silhouette are never
/// behind the data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Edge {
    pub segment: [DVec2; 2],
    pub behind: bool,
}

/// Whether the face of `world` on side `max` (else the min side) of axis
/// `k` is turned towards the eye of `projection`.
fn faces_the_eye(projection: &Projection, world: &WorldBox, k: usize, max: bool) -> bool {
    let outward = if max { 1.0 } else { -1.0 };
    match projection.orthographic {
        true => outward * -projection.frame.forward[k] > 0.0,
        false => match max {
            true => projection.frame.eye[k] > world.max[k],
            false => projection.frame.eye[k] < world.min[k],
        },
    }
}

/// [`box_segments`], each with whether it is a back edge (see [`Edge`]).
pub fn box_edges(view: &View, world: &WorldBox) -> Vec<Edge> {
    let Ok(projection) = Projection::new(view) else {
        return Vec::new();
    };
    let near = match projection.orthographic {
        // An orthographic ray starts on the eye's plane: nothing behind it
        // is seen, and nothing in front of it projects far out.
        true => 0.0,
        false => NEAR * world.size().length(),
    };
    let corners = world.corners().map(|c| projection.to_camera(c));
    WorldBox::edges()
        .into_iter()
        .filter_map(|(i, j)| {
            // The edge runs along the axis where its corners differ; it
            // joins the faces of the other two axes on corner i's sides.
            let along = (i ^ j).trailing_zeros() as usize;
            let behind = (0..3)
                .filter(|&k| k != along)
                .all(|k| !faces_the_eye(&projection, world, k, i >> k & 1 == 1));
            let (a, b) = clip_to_front(corners[i], corners[j], near)?;
            let (a, b) = (projection.to_image(a)?, projection.to_image(b)?);
            let segment = clip_to_image(a, b, projection.width, projection.height)?;
            Some(Edge { segment, behind })
        })
        .collect()
}

/// The parts of the image segment `a`-`b` not `covered` (sampled about
/// every half pixel): where a back edge shows, not hidden by the data.
pub fn uncovered_runs(segment: [DVec2; 2], covered: impl Fn(DVec2) -> bool) -> Vec<[DVec2; 2]> {
    let [a, b] = segment;
    let steps = ((b - a).length() * 2.0).ceil().max(1.0) as usize;
    let at = |i: usize| a.lerp(b, i as f64 / steps as f64);
    let mut runs = Vec::new();
    let mut start = None;
    for i in 0..=steps {
        match (covered(at(i)), start) {
            (false, None) => start = Some(i),
            (true, Some(from)) => {
                runs.push([at(from), at(i)]);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(from) = start {
        runs.push([at(from), b]);
    }
    runs.retain(|[p, q]| p != q);
    runs
}

/// The part of the camera-space segment `a`-`b` at depth `z >= near`, if
/// any: a segment wholly in front of the eye projects to a segment.
pub fn clip_to_front(a: DVec3, b: DVec3, near: f64) -> Option<(DVec3, DVec3)> {
    match (a.z >= near, b.z >= near) {
        (true, true) => Some((a, b)),
        (false, false) => None,
        (a_in, _) => {
            // Where the segment crosses z = near (the z differ here).
            let t = (near - a.z) / (b.z - a.z);
            let mut crossing = a.lerp(b, t);
            crossing.z = near; // exactly on the plane, whatever the rounding
            Some(match a_in {
                true => (a, crossing),
                false => (crossing, b),
            })
        }
    }
}

/// The part of the image segment `a`-`b` inside `[0, width] x [0,
/// height]` (Liang-Barsky), so that far-out endpoints near the eye never
/// reach the painter.
fn clip_to_image(a: DVec2, b: DVec2, width: f64, height: f64) -> Option<[DVec2; 2]> {
    let d = b - a;
    let (mut enter, mut leave) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-d.x, a.x),
        (d.x, width - a.x),
        (-d.y, a.y),
        (d.y, height - a.y),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
            continue;
        }
        let t = q / p;
        match p < 0.0 {
            true => enter = enter.max(t),
            false => leave = leave.min(t),
        }
    }
    (enter <= leave).then(|| [a + enter * d, a + leave * d])
}

/// The triad's axes as seen from the view's camera: label, unit-free
/// screen direction (x right, y down; its length is how much the axis
/// faces the image plane) and depth along the viewing direction, farthest
/// first, so that nearer axes are drawn over farther ones.
pub fn triad(view: &View, labels: &[String; 3]) -> Vec<(String, DVec2, f64, egui::Color32)> {
    let Ok(projection) = Projection::new(view) else {
        return Vec::new();
    };
    let f = &projection.frame;
    let mut axes: Vec<_> = AXES
        .iter()
        .zip(labels)
        .map(|(&(axis, colour), label)| {
            let screen = DVec2::new(axis.dot(f.right), -axis.dot(f.up));
            (label.clone(), screen, axis.dot(f.forward), colour)
        })
        .collect();
    axes.sort_by(|a, b| b.2.total_cmp(&a.2));
    axes
}

/// Paints the outline and the triad (its axes called `labels`) over the
/// image drawn in `rect` (in points), of the frame seen in `view`. Where
/// `covered` says an image pixel shows something opaque (an iso-surface),
/// a back edge is not drawn over it: the surface hides it.
pub fn paint(
    painter: &egui::Painter,
    rect: egui::Rect,
    view: &View,
    world: &WorldBox,
    labels: &[String; 3],
    covered: Option<&dyn Fn(DVec2) -> bool>,
) {
    let painter = painter.with_clip_rect(rect.intersect(painter.clip_rect()));
    let scale = DVec2::new(
        rect.width() as f64 / view.width as f64,
        rect.height() as f64 / view.height as f64,
    );
    let to_screen =
        |p: DVec2| rect.min + egui::vec2((p.x * scale.x) as f32, (p.y * scale.y) as f32);
    let outline = egui::Stroke::new(1.0, OUTLINE);
    for edge in box_edges(view, world) {
        let runs = match (edge.behind, covered) {
            (true, Some(covered)) => uncovered_runs(edge.segment, covered),
            _ => vec![edge.segment],
        };
        for [a, b] in runs {
            painter.line_segment([to_screen(a), to_screen(b)], outline);
        }
    }
    // The triad: about a sixth of the image's smaller side, at most 40 points.
    let length = (rect.width().min(rect.height()) / 6.0).min(40.0);
    let origin = egui::pos2(rect.left() + 1.4 * length, rect.bottom() - 1.4 * length);
    let font = egui::FontId::proportional((length * 0.4).clamp(9.0, 14.0));
    for (label, direction, _, colour) in triad(view, labels) {
        let tip = origin + length * egui::vec2(direction.x as f32, direction.y as f32);
        painter.line_segment([origin, tip], egui::Stroke::new(2.0, colour));
        let beyond = tip + 0.3 * length * egui::vec2(direction.x as f32, direction.y as f32);
        painter.text(
            beyond,
            egui::Align2::CENTER_CENTER,
            label,
            font.clone(),
            colour,
        );
    }
}

#[cfg(test)]
mod tests;
