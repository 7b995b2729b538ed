//! A 5-dimensional sparse grid through the real MPI job: a viewer's new
//! reduction (a slider moved, an axis integrated, the volume axes swapped)
//! restarts the frame, every rank rebuilds its 3D grid, and the streamed
//! floats are bit for bit `render-node render` of the same reduction, with
//! 1, 2 and 3 render ranks; a reduction that does not fit the data is
//! refused by name and the job serves on.

use sparsecast_tests::{
    digest, five_dimensional_grid, headless, read_exr, read_png, render_offline, same_bits, Job,
    JobSpec, Scratch,
};

fn scene(grid: &std::path::Path, reduction: &str) -> String {
    format!(
        "dataset = {:?}\nreduction = {reduction}\n\n[view]\nwidth = 40\nheight = 32\n\n[shading]\nmode = \"xray\"\nstep = 0.01\nexposure = 3.0\n",
        grid.to_str().unwrap()
    )
}

#[test]
fn a_new_reduction_restarts_the_frame_as_render_node_renders_it_with_one_two_and_three_ranks() {
    let scratch = Scratch::new();
    let grid = five_dimensional_grid(&scratch, 5);
    let first = r#"["x", "y", "z", 0.25, 0.5]"#;
    let scene_file = scratch.path("five.toml");
    std::fs::write(&scene_file, scene(&grid, first)).unwrap();
    // The slider moved to a dyadic plane, the fifth axis integrated, and x
    // and z swapped.
    let later = r#"["z", "y", "x", 0.625, "marginal"]"#;
    let offline = read_exr(&render_offline(
        &scratch,
        "later",
        &scene(&grid, later),
        "later.exr",
    ))
    .1;
    let offline_first = read_exr(&render_offline(
        &scratch,
        "first",
        &scene(&grid, first),
        "first.exr",
    ))
    .1;
    assert!(
        !same_bits(&offline, &offline_first),
        "the reduction changes the frame"
    );
    let mut reference: Option<String> = None;
    for ranks in [1, 2, 3] {
        let mut job = Job::start(&JobSpec {
            render_ranks: ranks,
            relay_args: &["--scene", scene_file.to_str().unwrap()],
            ..Default::default()
        })
        .unwrap();
        // The scene's own first frame, with its reduction.
        let first_exr = scratch.path(&format!("first-{ranks}.exr"));
        let result = headless(&job, &["--float"], &first_exr).unwrap();
        assert!(result.status.success(), "{}", job.stderr());
        assert!(
            same_bits(&read_exr(&first_exr).1, &offline_first),
            "{ranks} ranks: first frame"
        );
        // Then a viewer asks for the scene's rendering with a new reduction.
        let rendering = scratch.path("later.json");
        std::fs::write(&rendering, rendering_json(later)).unwrap();
        let exr = scratch.path(&format!("later-{ranks}.exr"));
        let png = scratch.path(&format!("later-{ranks}.png"));
        let args = [
            "--rendering",
            rendering.to_str().unwrap(),
            "--float",
            "-o",
            png.to_str().unwrap(),
        ];
        let result = headless(&job, &args, &exr).unwrap();
        let stdout = String::from_utf8_lossy(&result.stdout);
        assert!(result.status.success(), "{stdout}\n{}", job.stderr());
        let streamed = read_exr(&exr).1;
        assert!(
            same_bits(&streamed, &offline),
            "{ranks} ranks: streamed floats differ from render-node render"
        );
        let snapshot = digest(&read_png(&png).unwrap());
        match &reference {
            None => {
                insta::assert_snapshot!("five_dimensional_later_reduction", snapshot);
                reference = Some(snapshot);
            }
            Some(first) => assert_eq!(&snapshot, first, "{ranks} ranks"),
        }
        // A reduction of four axes for data of five: refused by name.
        let bad_file = scratch.path("bad.json");
        std::fs::write(&bad_file, rendering_json(r#"["x", "y", "z", 0.5]"#)).unwrap();
        let refused = headless(
            &job,
            &["--rendering", bad_file.to_str().unwrap()],
            &scratch.path("bad.png"),
        )
        .unwrap();
        let said = String::from_utf8_lossy(&refused.stdout).into_owned()
            + &String::from_utf8_lossy(&refused.stderr);
        assert!(!refused.status.success(), "{said}");
        assert!(
            said.contains("reduction names 4 axes but the data have 5"),
            "{said}"
        );
        assert!(job.stop().unwrap().success(), "{}", job.stderr());
    }
}

/// The scene's rendering as a viewer sends it, with `reduction`.
fn rendering_json(reduction: &str) -> String {
    format!(
        r#"{{"shading": {{"mode": "xray", "step": 0.01, "exposure": 3.0}}, "tolerance": 0, "display_tolerance": 0.5, "reduction": {reduction}}}"#
    )
}
