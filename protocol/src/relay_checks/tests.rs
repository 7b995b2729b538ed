//! Hostile messages, each refused by the field it gets wrong.

use super::*;
use crate::message::{Camera, DatasetFacts, View};
use crate::scene_file::{DataSource, WorldBox};
use crate::Rendering;

fn welcome() -> Welcome {
    Welcome {
        protocol_version: PROTOCOL_VERSION,
        relay_version: "test".into(),
        render_ranks: 3,
        dataset: Some(DatasetFacts {
            value_range: [-0.5, 1.25],
            histogram: vec![1; crate::HISTOGRAM_BINS],
            ..Default::default()
        }),
    }
}

fn start() -> FrameStart {
    FrameStart {
        epoch: 2,
        view: View {
            camera: Camera {
                eye: [2.0, 1.5, 2.5],
                target: [0.5; 3],
                up: [0.0, 1.0, 0.0],
                vertical_fov_deg: 30.0,
                orthographic_height: None,
            },
            width: 9,
            height: 5,
            pixel_format: PixelFormat::Rgba8,
        },
        rendering: Rendering::default(),
        render_ranks: 2,
        selector: Selector::Shuffled,
    }
}

fn refused<T>(check: impl Fn(&T) -> Result<(), String>, value: T, needles: &[&str]) {
    let error = check(&value).expect_err("refused");
    for needle in needles {
        assert!(error.contains(needle), "{error:?} lacks {needle:?}");
    }
}

#[test]
fn a_sound_welcome_and_frame_start_pass() {
    assert_eq!(check_welcome(&welcome()), Ok(()));
    let mut bare = welcome();
    bare.dataset = None;
    assert_eq!(check_welcome(&bare), Ok(()));
    assert_eq!(check_frame_start(&start()), Ok(()));
    for selector in Selector::ALL.into_iter().filter(|s| *s != Selector::Best) {
        assert_eq!(
            check_frame_start(&FrameStart {
                selector,
                ..start()
            }),
            Ok(())
        );
    }
    // More ranks than pixels is a frame in which some ranks render nothing.
    let many = FrameStart {
        render_ranks: MAX_RENDER_RANKS,
        ..start()
    };
    assert_eq!(check_frame_start(&many), Ok(()));
}

#[test]
fn hostile_welcomes_are_refused_by_field() {
    let with = |edit: &dyn Fn(&mut Welcome)| {
        let mut w = welcome();
        edit(&mut w);
        w
    };
    refused(
        check_welcome,
        with(&|w| w.protocol_version = 99),
        &["welcome: protocol_version 99"],
    );
    refused(
        check_welcome,
        with(&|w| w.render_ranks = 0),
        &["welcome: render_ranks is 0"],
    );
    refused(
        check_welcome,
        with(&|w| w.render_ranks = u32::MAX),
        &["welcome: render_ranks 4294967295 exceeds the limit of 65536"],
    );
    let facts = |w: &mut Welcome| w.dataset.as_mut().unwrap().clone();
    refused(
        check_welcome,
        with(&|w| {
            let mut f = facts(w);
            f.histogram = vec![0; 1_000_000];
            w.dataset = Some(f);
        }),
        &["welcome: dataset.histogram has 1000000 bins"],
    );
    for range in [
        [f64::NAN, 1.0],
        [0.0, f64::INFINITY],
        [f64::NEG_INFINITY, 0.0],
        [2.0, 1.0],
    ] {
        refused(
            check_welcome,
            with(&|w| w.dataset.as_mut().unwrap().value_range = range),
            &["welcome: dataset.value_range"],
        );
    }
}

#[test]
fn hostile_frame_starts_are_refused_by_field() {
    let with = |edit: &dyn Fn(&mut FrameStart)| {
        let mut s = start();
        edit(&mut s);
        s
    };
    for (width, height) in [
        (0, 5),
        (9, 0),
        (u32::MAX, u32::MAX),
        (u32::MAX, 1),
        (1 << 20, 1 << 20),
    ] {
        refused(
            check_frame_start,
            with(&|s| (s.view.width, s.view.height) = (width, height)),
            &["frame start: view: image size"],
        );
    }
    refused(
        check_frame_start,
        with(&|s| s.view.camera.eye[0] = f64::NAN),
        &["frame start: view:"],
    );
    let reduction = |text: &str| Some(serde_json::from_str(text).unwrap());
    refused(
        check_frame_start,
        with(&|s| s.rendering.reduction = reduction(r#"["x","y","x",0.5]"#)),
        &["frame start: rendering:", "axes 0 and 2"],
    );
    refused(
        check_frame_start,
        with(&|s| {
            s.rendering.reduction = reduction(&format!("[\"x\",\"y\",\"z\"{}]", ",0.5".repeat(8)))
        }),
        &["reduction's axes is 11, not 3 to 10"],
    );
    let mut welcome = welcome();
    for dimensions in [0, 2, 11, u32::MAX] {
        welcome.dataset.as_mut().unwrap().dimensions = dimensions;
        refused(
            check_welcome,
            welcome.clone(),
            &["dataset.dimensions", "not 3 to 10"],
        );
    }
    refused(
        check_frame_start,
        with(&|s| s.view.camera.vertical_fov_deg = 400.0),
        &["frame start: view:"],
    );
    refused(
        check_frame_start,
        with(&|s| s.render_ranks = 0),
        &["frame start: render_ranks is 0"],
    );
    refused(
        check_frame_start,
        with(&|s| s.render_ranks = MAX_RENDER_RANKS + 1),
        &["frame start: render_ranks 65537 exceeds"],
    );
    refused(
        check_frame_start,
        with(&|s| s.render_ranks = u32::MAX),
        &["frame start: render_ranks 4294967295 exceeds"],
    );
    refused(
        check_frame_start,
        with(&|s| s.selector = Selector::Best),
        &["frame start: selector is `best`"],
    );
    refused(
        check_frame_start,
        with(&|s| s.rendering.tolerance = f64::NAN),
        &["frame start: rendering: tolerance"],
    );
    refused(
        check_frame_start,
        with(&|s| s.rendering.display_tolerance = -1.0),
        &["frame start: rendering: display_tolerance"],
    );
    refused(
        check_frame_start,
        with(&|s| s.rendering.display_tolerance = f64::NAN),
        &["frame start: rendering: display_tolerance"],
    );
    refused(
        check_frame_start,
        with(&|s| s.rendering.shading.step = 0.0),
        &["frame start: rendering: shading.step"],
    );
    refused(
        check_frame_start,
        with(&|s| s.rendering.shading.mode = crate::rendering::Mode::Volume),
        &["frame start: rendering: shading.transfer is empty"],
    );
}

#[test]
fn epochs_ahead_of_the_frame_are_refused_and_older_ones_are_stale() {
    assert_eq!(check_epoch("pixels", 4, 4), Ok(true));
    assert_eq!(check_epoch("pixels", 3, 4), Ok(false));
    assert_eq!(check_epoch("progress", 0, u64::MAX), Ok(false));
    let error = check_epoch("progress", u64::MAX, 4).unwrap_err();
    assert!(
        error.starts_with("progress: epoch 18446744073709551615 is ahead of the frame's epoch 4")
    );
}

fn slots() -> Slots {
    Slots::new(9, 5, 2, Selector::Shuffled)
}

fn batch(rank: u32, first_slot: u32, pixels: usize, format: PixelFormat) -> PixelBatch {
    PixelBatch {
        epoch: 2,
        rank,
        first_slot,
        format,
        rgba: vec![7; pixels * format.bytes_per_pixel()],
    }
}

#[test]
fn hostile_batches_are_refused_by_field() {
    let slots = slots();
    let rgba8 = PixelFormat::Rgba8;
    let check = |b: &PixelBatch| check_batch(b, rgba8, &slots);
    for rank in 0..2 {
        let share = slots.rays_of(rank) as u32;
        assert_eq!(check(&batch(rank, 0, share as usize, rgba8)), Ok(()));
        assert_eq!(check(&batch(rank, share, 0, rgba8)), Ok(()));
        assert_eq!(check(&batch(rank, share - 1, 1, rgba8)), Ok(()));
        refused(
            check,
            batch(rank, share - 1, 2, rgba8),
            &[&format!(
                "pixels: rank {rank} first_slot {} and count 2 reach past the rank's {share} rays",
                share - 1
            )],
        );
        refused(check, batch(rank, share + 1, 0, rgba8), &["reach past"]);
    }
    refused(
        check,
        batch(2, 0, 1, rgba8),
        &["pixels: rank 2 but the frame has 2 render ranks"],
    );
    refused(
        check,
        batch(u32::MAX, 0, 1, rgba8),
        &["pixels: rank 4294967295"],
    );
    // first_slot + count past u32: counted in u64, no wrap to a small slot.
    refused(
        check,
        batch(0, u32::MAX, 1, rgba8),
        &["first_slot 4294967295 and count 1"],
    );
    refused(
        check,
        batch(0, u32::MAX, 0, rgba8),
        &["first_slot 4294967295 and count 0"],
    );
    refused(
        check,
        batch(0, 0, 1, PixelFormat::Rgba8Float),
        &["pixels: format Rgba8Float but the frame's format is Rgba8"],
    );
    let mut ragged = batch(0, 0, 1, rgba8);
    ragged.rgba.push(0);
    refused(
        check,
        ragged,
        &["pixels: 5 bytes are not a whole number of 4-byte pixels"],
    );
    let float = PixelFormat::Rgba8Float;
    let mut ragged = batch(0, 0, 1, float);
    ragged.rgba.truncate(19);
    refused(
        |b: &PixelBatch| check_batch(b, float, &slots),
        ragged,
        &["19 bytes are not a whole number of 20-byte pixels"],
    );
}

fn progress() -> Progress {
    let slots = slots();
    Progress {
        epoch: 2,
        done: 10,
        total: 45,
        rank_done: vec![slots.rays_of(0), 3],
        rays_per_second: 1e6,
    }
}

#[test]
fn hostile_progress_is_refused_by_field() {
    let slots = slots();
    let check = |p: &Progress| check_progress(p, &slots);
    assert_eq!(check(&progress()), Ok(()));
    assert_eq!(
        check(&Progress {
            rays_per_second: 0.0,
            done: 45,
            ..progress()
        }),
        Ok(())
    );
    let with = |edit: &dyn Fn(&mut Progress)| {
        let mut p = progress();
        edit(&mut p);
        p
    };
    let share = slots.rays_of(0);
    refused(
        check,
        with(&|p| p.rank_done[0] = share + 1),
        &[&format!(
            "rank_done[0] is {}, more than the rank's {share} rays",
            share + 1
        )],
    );
    refused(
        check,
        with(&|p| p.rank_done = vec![0; 1_000_000]),
        &["progress: rank_done has 1000000 entries but the frame has 2 render ranks"],
    );
    refused(
        check,
        with(&|p| p.rank_done = vec![]),
        &["rank_done has 0 entries"],
    );
    refused(
        check,
        with(&|p| p.rank_done[1] = u64::MAX),
        &[&format!(
            "progress: rank_done[1] is 18446744073709551615, more than the rank's {} rays",
            slots.rays_of(1)
        )],
    );
    refused(
        check,
        with(&|p| p.done = 46),
        &["progress: done 46 exceeds total 45"],
    );
    refused(
        check,
        with(&|p| p.total = u64::MAX),
        &["progress: total 18446744073709551615 but the frame has 45 pixels"],
    );
    refused(check, with(&|p| p.total = 0), &["progress: total 0"]);
    for rate in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1.0] {
        refused(
            check,
            with(&|p| p.rays_per_second = rate),
            &[&format!(
                "progress: rays_per_second {rate} is not a finite number"
            )],
        );
    }
}

#[test]
fn a_frame_done_must_count_the_frames_pixels() {
    let done = |pixels| FrameDone {
        epoch: 2,
        pixels,
        elapsed_ms: u64::MAX,
    };
    assert_eq!(check_frame_done(&done(45), 45), Ok(()));
    refused(
        |d: &FrameDone| check_frame_done(d, 45),
        done(u64::MAX),
        &["frame done: pixels 18446744073709551615 but the frame has 45"],
    );
}

/// A welcome whose dataset carries a world box and a data source.
fn welcome_with(world_box: Option<WorldBox>, source: Option<DataSource>) -> Welcome {
    let mut welcome = welcome();
    let facts = welcome.dataset.as_mut().unwrap();
    (facts.world_box, facts.source) = (world_box, source);
    welcome
}

fn function(name: &str, level: Option<u32>) -> DataSource {
    DataSource {
        function: Some(name.into()),
        level,
        basis: Some("linearBoundary".into()),
        dataset: None,
        dimensions: None,
    }
}

fn file(path: &str) -> DataSource {
    DataSource {
        dataset: Some(path.into()),
        ..Default::default()
    }
}

#[test]
fn a_welcome_world_box_and_data_source_are_checked_by_field() {
    let unit = Some(WorldBox::default());
    for sound in [
        welcome_with(unit, Some(function("blobs", Some(6)))),
        welcome_with(unit, Some(file("/data/head.sgrid"))),
        welcome_with(None, None),
    ] {
        assert_eq!(check_welcome(&sound), Ok(()));
    }
    let flat = WorldBox {
        min: [0.0; 3],
        max: [1.0, 0.0, 1.0],
    };
    let infinite = WorldBox {
        min: [0.0; 3],
        max: [f64::INFINITY, 1.0, 1.0],
    };
    for world in [flat, infinite] {
        refused(
            check_welcome,
            welcome_with(Some(world), None),
            &["welcome: dataset.world_box", "finite min < max"],
        );
    }
    let long_path = format!("/{}", "a".repeat(MAX_PATH_LEN));
    let control = DataSource {
        function: Some("blobs\n".into()),
        ..function("blobs", Some(6))
    };
    let both = DataSource {
        dataset: Some("/data/head.sgrid".into()),
        ..function("blobs", Some(6))
    };
    let cases = [
        (function("blobs", None), "neither a function with its level"),
        (DataSource::default(), "neither"),
        (both, "neither"),
        (
            function(&"f".repeat(100), Some(3)),
            "source.function is longer",
        ),
        (
            control,
            "source.function is longer than 64 bytes or holds control",
        ),
        (file("relative/head.sgrid"), "not an absolute path"),
        (file(&long_path), "source.dataset is 4097 bytes long"),
    ];
    for (source, needle) in cases {
        refused(check_welcome, welcome_with(unit, Some(source)), &[needle]);
    }
}

#[test]
fn fitted_exposures_are_positive_numbers_or_refused() {
    let with = |xray: f64, mip: f64| {
        let mut w = welcome();
        w.dataset.as_mut().unwrap().fitted = Some(crate::Fitted {
            xray_exposure: xray,
            mip_exposure: mip,
            ..Default::default()
        });
        w
    };
    assert_eq!(check_welcome(&with(0.02, 1.5)), Ok(()));
    refused(
        check_welcome,
        with(f64::NAN, 1.0),
        &["dataset.fitted.xray_exposure", "NaN"],
    );
    refused(
        check_welcome,
        with(1.0, 0.0),
        &["dataset.fitted.mip_exposure"],
    );
    refused(
        check_welcome,
        with(1.0, f64::INFINITY),
        &["dataset.fitted.mip_exposure"],
    );
    refused(
        check_welcome,
        with(-1.0, 1.0),
        &["dataset.fitted.xray_exposure"],
    );
}

#[test]
fn a_fitted_transfer_function_or_surface_that_no_rendering_may_have_is_refused_by_name() {
    use crate::rendering::{ControlPoint, IsoSurface};
    let with = |transfer: Vec<ControlPoint>, isosurfaces: Vec<IsoSurface>| {
        let mut w = welcome();
        w.dataset.as_mut().unwrap().fitted = Some(crate::Fitted {
            xray_exposure: 1.0,
            mip_exposure: 1.0,
            transfer,
            isosurfaces,
        });
        w
    };
    let point = |value: f64, density: f64| ControlPoint {
        value,
        color: [0.5; 3],
        density,
    };
    let surface = |value: f64, opacity: f64| IsoSurface {
        value,
        color: [0.5; 3],
        opacity,
    };
    assert_eq!(
        check_welcome(&with(
            vec![point(0.0, 0.0), point(1.0, 2.0)],
            vec![surface(0.5, 1.0)]
        )),
        Ok(())
    );
    refused(
        check_welcome,
        with(vec![point(1.0, 0.0), point(0.0, 2.0)], Vec::new()),
        &["dataset.fitted.transfer", "not sorted"],
    );
    refused(
        check_welcome,
        with(vec![point(f64::NAN, 0.0)], Vec::new()),
        &["dataset.fitted.transfer", "finite"],
    );
    refused(
        check_welcome,
        with((0..300).map(|i| point(i as f64, 1.0)).collect(), Vec::new()),
        &["dataset.fitted.transfer", "300 control points"],
    );
    refused(
        check_welcome,
        with(Vec::new(), vec![surface(0.5, 0.0)]),
        &["dataset.fitted.isosurfaces", "opacity"],
    );
    refused(
        check_welcome,
        with(Vec::new(), vec![surface(0.5, 1.0); 17]),
        &["dataset.fitted.isosurfaces", "17 surfaces"],
    );
}

#[test]
fn anatomical_axes_are_three_letters_of_the_three_pairs() {
    let with = |axes: &str| {
        let mut w = welcome();
        w.dataset.as_mut().unwrap().axes = Some(axes.into());
        w
    };
    for good in ["RAS", "LPS", "ASR", "LAI"] {
        assert_eq!(check_welcome(&with(good)), Ok(()), "{good}");
    }
    for bad in [
        "",
        "RA",
        "RRS",
        "RASX",
        "xyz",
        "R\u{1b}S",
        &"R".repeat(10_000),
    ] {
        refused(check_welcome, with(bad), &["dataset.axes"]);
    }
}
