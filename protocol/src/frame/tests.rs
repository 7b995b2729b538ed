use super::*;
use crate::order::Selector;
use crate::Rendering;
use proptest::prelude::*;

fn camera() -> Camera {
    Camera {
        eye: [2.0, 1.5, 2.5],
        target: [0.5; 3],
        up: [0.0, 1.0, 0.0],
        vertical_fov_deg: 40.0,
        orthographic_height: None,
    }
}

/// A rendering with every part set: a transfer function and a surface.
fn volume_rendering() -> Rendering {
    use crate::rendering::{ControlPoint, IsoSurface, Mode, Shading};
    Rendering {
        shading: Shading {
            mode: Mode::Volume,
            transfer: vec![ControlPoint {
                value: 0.25,
                color: [0.1, 0.2, 0.9],
                density: 3.0,
            }],
            isosurfaces: vec![IsoSurface {
                value: 0.5,
                color: [1.0, 0.7, 0.3],
                opacity: 0.4,
            }],
            ..Shading::default()
        },
        tolerance: 1e-3,
        display_tolerance: 2.0,
        reduction: Some(serde_json::from_str(r#"["z", 0.25, "x", "marginal", "y"]"#).unwrap()),
    }
}

fn samples() -> Vec<Message> {
    let view = View {
        camera: camera(),
        width: 64,
        height: 48,
        pixel_format: Default::default(),
    };
    vec![
        Message::Hello(Hello {
            protocol_version: 1,
            token: "abc".into(),
            client: "t".into(),
        }),
        Message::Welcome(Welcome {
            protocol_version: 1,
            relay_version: "0.1.0".into(),
            render_ranks: 3,
            dataset: Some(DatasetFacts {
                description: "blobs".into(),
                basis: "linear".into(),
                storage: "regular".into(),
                level: 6,
                points: 2561,
                value_range: [-0.5, 1.25],
                histogram: vec![3, 0, 7],
                world_box: Some(crate::scene_file::WorldBox {
                    min: [-1.0, 0.0, 0.0],
                    max: [1.0, 2.0, 0.5],
                }),
                source: Some(crate::scene_file::DataSource {
                    function: Some("blobs".into()),
                    level: Some(6),
                    basis: Some("linear".into()),
                    dataset: None,
                    dimensions: None,
                }),
                dimensions: 5,
                grid_points: Some(98_785),
                fitted: Some(crate::Fitted {
                    xray_exposure: 0.04,
                    mip_exposure: 1.5,
                    transfer: volume_rendering().shading.transfer,
                    isosurfaces: vec![crate::rendering::IsoSurface {
                        value: -0.5,
                        color: [0.2, 0.4, 1.0],
                        opacity: 0.5,
                    }],
                }),
                axes: Some("RAS".into()),
            }),
        }),
        Message::ViewChange(ViewChange {
            view,
            rendering: None,
        }),
        Message::FrameStart(FrameStart {
            epoch: 7,
            view,
            rendering: Rendering::default(),
            render_ranks: 3,
            selector: Selector::Linear,
        }),
        Message::Pixels(PixelBatch {
            epoch: 7,
            rank: 2,
            first_slot: 10,
            format: crate::message::PixelFormat::Rgba8,
            rgba: vec![1, 2, 3, 4, 5, 6, 7, 8],
        }),
        Message::Progress(Progress {
            epoch: 7,
            done: 10,
            total: 3072,
            rank_done: vec![4, 6],
            rays_per_second: 1.5e6,
        }),
        Message::FrameDone(FrameDone {
            epoch: 7,
            pixels: 3072,
            elapsed_ms: 12,
        }),
        Message::Error(ErrorMessage {
            code: ErrorCode::BadToken,
            message: "no".into(),
        }),
        Message::ViewChange(ViewChange {
            view: View {
                pixel_format: PixelFormat::Rgba8Float,
                ..view
            },
            rendering: Some(volume_rendering()),
        }),
        Message::Pixels(PixelBatch {
            epoch: 7,
            rank: 1,
            first_slot: 3,
            format: PixelFormat::Rgba8Float,
            rgba: (0..40).collect(),
        }),
        Message::Pixels(PixelBatch {
            epoch: 8,
            rank: 2,
            first_slot: 5,
            format: PixelFormat::Value,
            rgba: [0.25f32, -3.5, f32::INFINITY]
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect(),
        }),
    ]
}

#[test]
fn value_batches_are_kind_10_of_four_bytes_a_pixel() {
    let batch = PixelBatch {
        epoch: 1,
        rank: 0,
        first_slot: 0,
        format: PixelFormat::Value,
        rgba: vec![0; 12],
    };
    assert_eq!(batch.count(), 3);
    let mut body = BytesMut::new();
    encode_body(&Message::Pixels(batch), &mut body);
    assert_eq!(body[0], 10);
    let error = decode_body(&body[..body.len() - 1])
        .unwrap_err()
        .to_string();
    assert!(error.contains("3 pixels of 4 bytes"), "{error}");
}

#[test]
fn float_batches_carry_twenty_bytes_a_pixel_and_wrong_lengths_are_named() {
    let batch = PixelBatch {
        epoch: 1,
        rank: 0,
        first_slot: 0,
        format: PixelFormat::Rgba8Float,
        rgba: vec![0; 60],
    };
    assert_eq!(batch.count(), 3);
    let mut body = BytesMut::new();
    encode_body(&Message::Pixels(batch), &mut body);
    assert_eq!(body[0], 9);
    // A float batch's header counting 3 pixels, with one byte missing.
    let error = decode_body(&body[..body.len() - 1])
        .unwrap_err()
        .to_string();
    assert!(error.contains("3 pixels of 20 bytes"), "{error}");
    let mut pixel = Vec::new();
    PixelFormat::Rgba8Float.push(
        [1, 2, 3, 4],
        [0.5, -1.0, 1e30, f32::MIN_POSITIVE],
        &mut pixel,
    );
    assert_eq!(
        PixelFormat::Rgba8Float.split(&pixel),
        ([1, 2, 3, 4], [0.5, -1.0, 1e30, f32::MIN_POSITIVE])
    );
}

#[test]
fn every_message_round_trips() {
    for message in samples() {
        let mut buffer = BytesMut::new();
        encode_frame(&message, &mut buffer).unwrap();
        let (decoded, used) = parse_frame(&buffer).unwrap().unwrap();
        assert_eq!(decoded, message);
        assert_eq!(used, buffer.len());
    }
}

#[test]
fn a_pixel_costs_four_bytes_plus_a_share_of_the_header() {
    let batch = Message::Pixels(PixelBatch {
        epoch: 1,
        rank: 0,
        first_slot: 0,
        format: crate::message::PixelFormat::Rgba8,
        rgba: vec![0; 4 * 256],
    });
    let mut buffer = BytesMut::new();
    encode_frame(&batch, &mut buffer).unwrap();
    assert_eq!(buffer.len(), 4 + 1 + 20 + 1024);
}

#[test]
fn partial_frames_wait_for_more_bytes() {
    let mut buffer = BytesMut::new();
    encode_frame(&samples()[4], &mut buffer).unwrap();
    for cut in 0..buffer.len() {
        assert!(
            parse_frame(&buffer[..cut]).unwrap().is_none(),
            "cut at {cut}"
        );
    }
}

#[test]
fn oversize_lengths_are_refused_before_reading_the_body() {
    let mut buffer = ((MAX_FRAME_LEN + 1) as u32).to_be_bytes().to_vec();
    buffer.push(kind::PIXELS);
    assert!(matches!(
        parse_frame(&buffer),
        Err(ProtocolError::TooLarge { .. })
    ));
}

#[test]
fn bad_bodies_get_errors_that_name_the_problem() {
    assert!(matches!(decode_body(&[]), Err(ProtocolError::Empty)));
    assert!(matches!(
        decode_body(&[99]),
        Err(ProtocolError::UnknownKind(99))
    ));
    let err = decode_body(&[kind::HELLO, b'{']).unwrap_err();
    assert!(err.to_string().contains("malformed hello"), "{err}");
    let mut short = vec![kind::PIXELS];
    short.extend_from_slice(&[0; 16]);
    short.extend_from_slice(&5u32.to_le_bytes());
    short.extend_from_slice(&[0; 8]);
    let err = decode_body(&short).unwrap_err();
    assert!(
        err.to_string()
            .contains("header says 5 pixels of 4 bytes but 8 bytes follow"),
        "{err}"
    );
}

proptest! {
    #[test]
    fn decoding_arbitrary_bytes_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let _ = parse_frame(&bytes);
        let _ = decode_body(&bytes);
    }

    #[test]
    fn decoding_mutated_corpus_frames_never_panics(pick in any::<usize>(), flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..8)) {
        let corpus = corpus();
        let mut bytes = corpus[pick % corpus.len()].1.clone();
        for (at, value) in flips {
            let at = at % bytes.len().max(1);
            if let Some(byte) = bytes.get_mut(at) {
                *byte = value;
            }
        }
        let _ = parse_frame(&bytes);
    }
}

/// The fuzz corpus, `protocol/fuzz-corpus/`: `valid-NN.bin`, the encoded
/// frame of `samples()[NN]` (which pins the wire bytes of this version),
/// and `hostile-*.bin`, frames that must be refused. The mutation test
/// starts from all of them. `UPDATE_CORPUS=1` rewrites the valid ones.
fn corpus() -> Vec<(String, Vec<u8>)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz-corpus");
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .expect("protocol/fuzz-corpus")
        .map(|entry| {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&path).unwrap())
        })
        .collect();
    files.sort();
    files
}

#[test]
fn the_corpus_decodes_as_committed() {
    if std::env::var_os("UPDATE_CORPUS").is_some() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz-corpus");
        for (index, message) in samples().iter().enumerate() {
            let mut buffer = BytesMut::new();
            encode_frame(message, &mut buffer).unwrap();
            std::fs::write(dir.join(format!("valid-{index:02}.bin")), &buffer).unwrap();
        }
    }
    let corpus = corpus();
    let samples = samples();
    let valid: Vec<_> = corpus
        .iter()
        .filter(|(name, _)| name.starts_with("valid-"))
        .collect();
    assert_eq!(valid.len(), samples.len(), "one valid file per sample");
    for ((name, bytes), sample) in valid.into_iter().zip(&samples) {
        match parse_frame(bytes) {
            Ok(Some((message, used))) => {
                assert_eq!(&message, sample, "{name}");
                assert_eq!(used, bytes.len(), "{name}");
            }
            other => panic!("{name}: {other:?}"),
        }
    }
    for (name, bytes) in corpus
        .iter()
        .filter(|(name, _)| name.starts_with("hostile-"))
    {
        assert!(parse_frame(bytes).is_err(), "{name} was accepted");
    }
}

proptest! {
    /// Views are f64 cameras in JSON: every bit must survive, or a client
    /// could not recognise the frame of the view it asked for.
    #[test]
    fn views_round_trip_bit_for_bit(
        eye in proptest::array::uniform3(-1e6f64..1e6),
        fov in 1e-3f64..179.0,
        orthographic_height in proptest::option::of(1e-9f64..1e9),
    ) {
        let view = View {
            camera: Camera { eye, target: [0.5, 0.25, 1.0 / 3.0], up: [0.0, 1.0, 0.0], vertical_fov_deg: fov, orthographic_height },
            width: 7,
            height: 5,
            pixel_format: Default::default(),
        };
        let mut bytes = bytes::BytesMut::new();
        encode_frame(&Message::ViewChange(ViewChange { view, rendering: None }), &mut bytes).unwrap();
        let (decoded, _) = parse_frame(&bytes).unwrap().unwrap();
        prop_assert_eq!(decoded, Message::ViewChange(ViewChange { view, rendering: None }));
    }
}

/// A rendering written without `display_tolerance` (as by a version 7
/// peer, or by hand) decodes with half a step; one with it keeps its value;
/// a bad one decodes (checks are `Rendering::validate`'s) and is refused
/// there by name.
#[test]
fn a_rendering_without_display_tolerance_decodes_with_the_default() {
    let view = r#"{"camera":{"eye":[2,1.5,2.5],"target":[0.5,0.5,0.5],"up":[0,1,0],"vertical_fov_deg":40},"width":4,"height":3}"#;
    let body = |rendering: &str| {
        let mut body = vec![kind::VIEW_CHANGE];
        body.extend_from_slice(format!(r#"{{"view":{view},"rendering":{rendering}}}"#).as_bytes());
        body
    };
    let rendering_of = |rendering: &str| match decode_body(&body(rendering)).unwrap() {
        Message::ViewChange(ViewChange {
            rendering: Some(rendering),
            ..
        }) => rendering,
        other => panic!("{other:?}"),
    };
    let old = rendering_of(r#"{"shading":{"step":0.01,"exposure":2},"tolerance":0}"#);
    assert_eq!(
        old.display_tolerance,
        crate::rendering::DEFAULT_DISPLAY_TOLERANCE
    );
    let off = rendering_of(
        r#"{"shading":{"step":0.01,"exposure":2},"tolerance":0,"display_tolerance":0}"#,
    );
    assert_eq!(off.display_tolerance, 0.0);
    let bad = rendering_of(
        r#"{"shading":{"step":0.01,"exposure":2},"tolerance":0,"display_tolerance":-3}"#,
    );
    assert!(bad.validate().unwrap_err().contains("display_tolerance"));
    let error = decode_body(&body(
        r#"{"shading":{"step":0.01,"exposure":2},"tolerance":0,"display_tolerance":"half"}"#,
    ))
    .unwrap_err()
    .to_string();
    assert!(error.contains("malformed view change"), "{error}");
}

proptest! {
    /// A rendering's tolerances come back bit for bit, as views do.
    #[test]
    fn tolerances_round_trip_bit_for_bit(
        tolerance in 0.0f64..1e6,
        display_tolerance in 0.0f64..=255.0,
    ) {
        let rendering = Rendering { tolerance, display_tolerance, ..Rendering::default() };
        let message = Message::FrameStart(FrameStart {
            epoch: 1,
            view: View { camera: camera(), width: 4, height: 3, pixel_format: Default::default() },
            rendering,
            render_ranks: 2,
            selector: Selector::Linear,
        });
        let mut bytes = BytesMut::new();
        encode_frame(&message, &mut bytes).unwrap();
        let (decoded, _) = parse_frame(&bytes).unwrap().unwrap();
        let Message::FrameStart(start) = decoded else { panic!("not a frame start") };
        prop_assert_eq!(start.rendering.tolerance.to_bits(), tolerance.to_bits());
        prop_assert_eq!(start.rendering.display_tolerance.to_bits(), display_tolerance.to_bits());
    }
}

/// The attack of issue 16: a Hello whose `protocol_version` is 270000
/// quotes. serde's message quotes the input, escaping doubles it, and the
/// refusal used to be over a frame's limit: the relay's encoder panicked.
#[test]
fn a_refusal_of_any_frame_is_small_and_encodes() {
    let quotes = "\\\"".repeat(270_000);
    let hostile = format!(r#"{{"protocol_version":"{quotes}","token":"","client":""}}"#);
    let mut body = vec![1u8];
    body.extend_from_slice(hostile.as_bytes());
    let error = decode_body(&body).unwrap_err().to_string();
    assert!(error.len() < 2 * MAX_QUOTE_LEN, "{} bytes", error.len());
    let refusal = Message::Error(ErrorMessage::new(ErrorCode::Malformed, &error));
    encode_frame(&refusal, &mut BytesMut::new()).unwrap();
    // Whatever the text, the error the relay builds stays bounded.
    let long = ErrorMessage::new(ErrorCode::BadView, &"é".repeat(1 << 20));
    assert!(long.message.len() <= ErrorMessage::MAX_LEN + 32);
    assert!(long.message.ends_with("(2097152 bytes in all)"));
}

#[test]
fn an_oversize_message_is_refused_by_the_encoder_and_leaves_the_buffer_as_it_was() {
    let mut buffer = BytesMut::new();
    encode_frame(&samples()[4], &mut buffer).unwrap();
    let before = buffer.clone();
    let huge = Message::Error(ErrorMessage {
        code: ErrorCode::Unexpected,
        message: "x".repeat(MAX_FRAME_LEN),
    });
    match encode_frame(&huge, &mut buffer) {
        Err(ProtocolError::TooLarge { len, max }) => assert!(len > max),
        other => panic!("{other:?}"),
    }
    assert_eq!(buffer, before);
}

#[test]
fn truncation_cuts_on_a_character_boundary() {
    assert_eq!(truncated("short", 10), "short");
    let cut = truncated("ééééé", 3);
    assert!(
        cut.starts_with("é...") && cut.ends_with("(10 bytes in all)"),
        "{cut}"
    );
}

/// A view change naming an unknown colour map (a hostile or newer client)
/// is refused at decoding, naming the map and listing the known ones; one
/// without a colour map (a version 8 client's) decodes as grey.
#[test]
fn a_view_change_with_an_unknown_colormap_is_refused_by_name() {
    let view = r#"{"camera":{"eye":[2,1.5,2.5],"target":[0.5,0.5,0.5],"up":[0,1,0],"vertical_fov_deg":40},"width":4,"height":3}"#;
    let body = |shading: &str| {
        let mut body = vec![kind::VIEW_CHANGE];
        let change =
            format!(r#"{{"view":{view},"rendering":{{"shading":{shading},"tolerance":0}}}}"#);
        body.extend_from_slice(change.as_bytes());
        body
    };
    let error = decode_body(&body(r#"{"step":0.01,"exposure":2,"colormap":"jet"}"#))
        .unwrap_err()
        .to_string();
    assert!(error.contains("malformed view change"), "{error}");
    assert!(
        error.contains(
            "unknown colormap \"jet\": the colour maps are grey, viridis, inferno, cool_to_warm"
        ),
        "{error}"
    );
    let huge = format!(
        r#"{{"step":0.01,"exposure":2,"colormap":"{}"}}"#,
        "x".repeat(1 << 16)
    );
    let error = decode_body(&body(&huge)).unwrap_err().to_string();
    assert!(
        error.len() < 1024,
        "a bounded refusal: {} bytes",
        error.len()
    );
    match decode_body(&body(r#"{"step":0.01,"exposure":2}"#)).unwrap() {
        Message::ViewChange(ViewChange {
            rendering: Some(rendering),
            ..
        }) => assert_eq!(rendering.shading.colormap, crate::rendering::Colormap::Grey),
        other => panic!("{other:?}"),
    }
}
