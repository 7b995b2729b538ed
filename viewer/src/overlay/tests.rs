//! The outline's geometry: corners where the renderer's rays put them
//! (render-node's `camera` tests check the projection against its rays to
//! 1e-9 of the box), edges behind the eye cut, and no degenerate camera
//! panics or draws outside the image.

use super::*;
use protocol::Camera;

fn view(eye: [f64; 3], target: [f64; 3]) -> View {
    View {
        camera: Camera {
            eye,
            target,
            up: [0.0, 1.0, 0.0],
            vertical_fov_deg: 30.0,
            orthographic_height: None,
        },
        width: 160,
        height: 100,
        pixel_format: Default::default(),
    }
}

fn inside_image(segments: &[[DVec2; 2]], view: &View) {
    // Clipped to the image, up to rounding of 1e-9 pixels.
    let (w, h) = (view.width as f64, view.height as f64);
    for p in segments.iter().flatten() {
        assert!(p.is_finite(), "{p}");
        assert!(
            (-1e-9..=w + 1e-9).contains(&p.x) && (-1e-9..=h + 1e-9).contains(&p.y),
            "{p} outside {w}x{h}"
        );
    }
}

#[test]
fn a_box_seen_whole_draws_its_twelve_edges_through_its_projected_corners() {
    let v = view([3.5, 2.5, 4.5], [0.5; 3]);
    let world = WorldBox::default();
    let segments = box_segments(&v, &world);
    assert_eq!(segments.len(), 12);
    inside_image(&segments, &v);
    // Every endpoint is a corner's projection (to 1e-9 pixels).
    let projection = Projection::new(&v).unwrap();
    let corners: Vec<DVec2> = world
        .corners()
        .iter()
        .map(|&c| projection.project(c).unwrap())
        .collect();
    for p in segments.iter().flatten() {
        let nearest = corners
            .iter()
            .map(|c| c.distance(*p))
            .fold(f64::MAX, f64::min);
        assert!(nearest < 1e-9, "{p} is {nearest} px from every corner");
    }
    // The camera looks at the centre: it projects to the image's centre.
    let centre = projection.project(DVec3::splat(0.5)).unwrap();
    assert!(centre.distance(DVec2::new(80.0, 50.0)) < 1e-9, "{centre}");
}

#[test]
fn an_edge_through_the_eye_plane_is_cut_there_and_never_drawn_wrapped() {
    // In camera coordinates: one end 2 ahead, the other 2 behind.
    let (ahead, behind) = (DVec3::new(1.0, 0.0, 2.0), DVec3::new(-1.0, 0.5, -2.0));
    let (a, b) = clip_to_front(ahead, behind, 1e-3).unwrap();
    assert_eq!(a, ahead);
    assert_eq!(b.z, 1e-3);
    // On the segment: halfway plus the near plane's share.
    let t = (2.0 - 1e-3) / 4.0;
    assert!((b - ahead.lerp(behind, t)).length() < 1e-15, "{b}");
    assert_eq!(clip_to_front(behind, ahead, 1e-3).unwrap().1, ahead);
    assert_eq!(clip_to_front(behind, behind * 2.0, 1e-3), None);

    // A box wholly behind the eye draws nothing (projected naively, its
    // corners would land mirrored in the image).
    let away = view([0.5, 0.5, 3.0], [0.5, 0.5, 5.0]);
    assert!(box_segments(&away, &WorldBox::default()).is_empty());
    // The eye between the box's z faces, looking along -z from just
    // outside the x range: the four z edges cross the eye plane. Each drawn
    // piece starts at a corner in front and runs towards the eye's plane,
    // i.e. away from the image centre, never across it.
    let beside = view([-0.05, 0.5, 0.5], [-0.05, 0.5, -1.0]);
    let segments = box_segments(&beside, &WorldBox::default());
    inside_image(&segments, &beside);
    let projection = Projection::new(&beside).unwrap();
    for [start, end] in &segments {
        // The box (x > -1) is to the camera's right: every drawn point is
        // right of the image centre; a wrapped edge would cross to the left.
        for p in [start, end] {
            assert!(p.x >= 80.0 - 1e-9, "{p} drawn on the wrong side (wrapped)");
        }
    }
    // Corners in front of the eye (z < 0.5) are drawn, the others not.
    let front: Vec<DVec2> = WorldBox::default()
        .corners()
        .iter()
        .filter(|c| c.z < 0.5)
        .filter_map(|&c| projection.project(c))
        .collect();
    assert_eq!(front.len(), 4);
    assert!(!segments.is_empty());
}

#[test]
fn degenerate_cameras_draw_within_the_image_or_nothing() {
    let world = WorldBox {
        min: [-1.0, 0.0, 0.0],
        max: [1.0, 2.0, 0.5],
    };
    let mut views = vec![
        // Eye inside the box.
        view([0.0, 1.0, 0.25], [0.3, 1.2, 0.0]),
        // Eye on a face, and on an edge, and on a corner.
        view([0.0, 1.0, 0.5], [0.0, 1.0, 0.0]),
        view([1.0, 2.0, 0.25], [0.0, 1.0, 0.25]),
        view([1.0, 2.0, 0.5], [0.0, 0.0, 0.0]),
        // Far away and a hair from the box.
        view([1e11, 1e11, 1e11], [0.0; 3]),
        view([0.0, 1.0, 0.5 + 1e-300], [0.0, 1.0, 0.0]),
    ];
    // Orthographic versions of each, eye plane through the box.
    let ortho: Vec<View> = views
        .iter()
        .map(|v| {
            let mut v = *v;
            v.camera.orthographic_height = Some(3.0);
            v
        })
        .collect();
    views.extend(ortho);
    for v in &views {
        let segments = box_segments(v, &world);
        inside_image(&segments, v);
        assert_eq!(triad(v, &axis_labels(None, 3, None)).len(), 3);
    }
    // A camera the relay would refuse draws nothing rather than panic.
    let nowhere = view([0.5; 3], [0.5; 3]);
    assert!(box_segments(&nowhere, &world).is_empty());
    assert!(triad(&nowhere, &axis_labels(None, 3, None)).is_empty());
}

#[test]
fn the_triad_points_along_the_world_axes_as_the_camera_sees_them() {
    // Looking along -z with y up: X to the right, Y up (screen y down),
    // Z towards the viewer, drawn last (nearest).
    let front = view([0.5, 0.5, 3.0], [0.5, 0.5, 0.0]);
    let axes = triad(&front, &axis_labels(None, 3, None));
    let by_label = |l: &str| axes.iter().find(|a| a.0 == l).unwrap().1;
    assert!((by_label("X") - DVec2::new(1.0, 0.0)).length() < 1e-12);
    assert!((by_label("Y") - DVec2::new(0.0, -1.0)).length() < 1e-12);
    assert!(by_label("Z").length() < 1e-12);
    assert_eq!(axes.last().unwrap().0, "Z");
}

#[test]
fn anatomical_data_label_the_axes_where_they_point() {
    assert_eq!(
        axis_labels(Some("RAS"), 3, None),
        ["R", "A", "S"].map(String::from)
    );
    assert_eq!(
        axis_labels(None, 3, None),
        ["X", "Y", "Z"].map(String::from)
    );
    assert_eq!(
        axis_labels(Some("RA"), 3, None),
        ["X", "Y", "Z"].map(String::from)
    );
    // From the front of a head (anterior, +y), superior up: R points to
    // the screen's left, S up, A at the viewer.
    let front = view([0.5, 3.0, 0.5], [0.5, 0.5, 0.5]);
    let mut front = front;
    front.camera.up = [0.0, 0.0, 1.0];
    let axes = triad(&front, &axis_labels(Some("RAS"), 3, None));
    let by_label = |l: &str| axes.iter().find(|a| a.0 == l).unwrap().1;
    assert!((by_label("R") - DVec2::new(-1.0, 0.0)).length() < 1e-12);
    assert!((by_label("S") - DVec2::new(0.0, -1.0)).length() < 1e-12);
    assert_eq!(axes.last().unwrap().0, "A");
}

#[test]
fn the_triad_of_data_of_more_axes_names_the_data_axes_shown() {
    let reduction = |text: &str| -> protocol::Reduction { serde_json::from_str(text).unwrap() };
    let names = |list: [&str; 3]| list.map(String::from);
    // No reduction: the first three axes.
    assert_eq!(
        axis_labels(None, 5, None),
        names(["axis 0", "axis 1", "axis 2"])
    );
    // Axis 3 is the volume's x, axis 0 its y (axis 1 fixed).
    let swapped = reduction(r#"["y", 0.5, "z", "x", "marginal"]"#);
    assert_eq!(
        axis_labels(None, 5, Some(&swapped)),
        names(["axis 3", "axis 0", "axis 2"])
    );
    // The triad's x arrow (the world's x) carries the volume's x's name.
    let axes = triad(
        &view([0.5, 0.5, 3.0], [0.5; 3]),
        &axis_labels(None, 5, Some(&swapped)),
    );
    let by_label = |l: &str| axes.iter().find(|a| a.0 == l).unwrap().1;
    assert!((by_label("axis 3") - DVec2::new(1.0, 0.0)).length() < 1e-12);
    // Data of three axes keep their letters.
    let plain = reduction(r#"["x", "y", "z"]"#);
    assert_eq!(axis_labels(None, 3, Some(&plain)), names(["X", "Y", "Z"]));
}

/// Seen from beyond the box's max corner in every axis, three faces turn
/// to the eye: the three edges at the far (min) corner join only faces
/// turned away, the three at the near corner only faces turned to it, and
/// the six between are the silhouette. Orthographic views agree.
#[test]
fn the_back_edges_are_those_that_join_two_faces_turned_away() {
    let world = WorldBox::default();
    let mut orthographic = view([3.5, 2.5, 4.5], [0.5; 3]);
    orthographic.camera.orthographic_height = Some(2.0);
    for v in [view([3.5, 2.5, 4.5], [0.5; 3]), orthographic] {
        let edges = box_edges(&v, &world);
        assert_eq!(edges.len(), 12);
        let projection = Projection::new(&v).unwrap();
        let far = projection.project(DVec3::ZERO).unwrap();
        let behind: Vec<&Edge> = edges.iter().filter(|e| e.behind).collect();
        assert_eq!(behind.len(), 3, "{edges:?}");
        for edge in behind {
            let nearest = edge
                .segment
                .iter()
                .map(|p| p.distance(far))
                .fold(f64::MAX, f64::min);
            assert!(
                nearest < 1e-9,
                "a back edge away from the far corner: {edge:?}"
            );
        }
    }
    // From inside the box every face is turned away: all edges are behind.
    let inside = view([0.5, 0.5, 0.9], [0.5, 0.5, 0.0]);
    assert!(box_edges(&inside, &world).iter().all(|e| e.behind));
}

/// A back edge is cut where the picture covers it, and kept whole where
/// nothing does.
#[test]
fn a_back_edge_is_drawn_only_where_nothing_covers_it() {
    let segment = [DVec2::new(0.0, 10.0), DVec2::new(100.0, 10.0)];
    let runs = uncovered_runs(segment, |p| (40.0..60.0).contains(&p.x));
    assert_eq!(runs.len(), 2, "{runs:?}");
    assert_eq!(runs[0][0], segment[0]);
    assert!((runs[0][1].x - 40.0).abs() <= 0.5, "{runs:?}");
    assert!((runs[1][0].x - 60.0).abs() <= 0.5, "{runs:?}");
    assert_eq!(runs[1][1], segment[1]);
    assert_eq!(uncovered_runs(segment, |_| false), vec![segment]);
    assert!(uncovered_runs(segment, |_| true).is_empty());
}
