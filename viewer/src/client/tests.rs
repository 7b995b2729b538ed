//! A hostile relay: every bad message is refused by name, as a
//! [`BadMessage`], and none panics; and a stand-in relay on loopback whose
//! bad welcome `connect` refuses.

use super::*;
use protocol::order::{PixelOrder, Selector, Slots};
use protocol::{Camera, ErrorCode, ErrorMessage, PixelBatch, PixelFormat, Rendering};

pub(crate) fn welcome(render_ranks: u32) -> Welcome {
    Welcome {
        protocol_version: PROTOCOL_VERSION,
        relay_version: "test".into(),
        render_ranks,
        dataset: None,
    }
}

pub(crate) fn start(epoch: u64) -> protocol::FrameStart {
    protocol::FrameStart {
        epoch,
        view: View {
            camera: Camera {
                eye: [2.0, 1.5, 2.5],
                target: [0.5; 3],
                up: [0.0, 1.0, 0.0],
                vertical_fov_deg: 30.0,
                orthographic_height: None,
            },
            width: 12,
            height: 7,
            pixel_format: PixelFormat::Rgba8,
        },
        rendering: Rendering::default(),
        render_ranks: 2,
        selector: Selector::Tiles,
    }
}

fn slots() -> Slots {
    let start = start(0);
    let order = PixelOrder::new(start.view.width, start.view.height);
    Slots::with_order(&order, start.render_ranks, start.selector)
}

fn batch(epoch: u64, rank: u32, first_slot: u32, pixels: usize) -> Message {
    Message::Pixels(PixelBatch {
        epoch,
        rank,
        first_slot,
        format: PixelFormat::Rgba8,
        rgba: vec![200; 4 * pixels],
    })
}

/// Every rank's whole share, as the relay sends it.
fn every_pixel(epoch: u64) -> Vec<Message> {
    let slots = slots();
    (0..2)
        .map(|rank| batch(epoch, rank, 0, slots.rays_of(rank) as usize))
        .collect()
}

/// Every pixel of the frame `start` (of [`start`]'s size), its progress
/// and its end, as a relay sends them.
pub(crate) fn every_pixel_of(start: &protocol::FrameStart) -> Vec<Message> {
    let mut messages = every_pixel(start.epoch);
    messages.push(Message::Progress(progress(start.epoch)));
    messages.push(done(start.epoch));
    messages
}

fn progress(epoch: u64) -> Progress {
    let slots = slots();
    Progress {
        epoch,
        done: 84,
        total: 84,
        rank_done: vec![slots.rays_of(0), slots.rays_of(1)],
        rays_per_second: 2.5e6,
    }
}

fn done(epoch: u64) -> Message {
    Message::FrameDone(FrameDone {
        epoch,
        pixels: 84,
        elapsed_ms: 12,
    })
}

/// A reception of a 2-rank relay that has seen `messages`, all accepted.
fn after(messages: Vec<Message>) -> Reception {
    let mut reception = Reception::new(&welcome(2));
    for message in messages {
        reception.apply(message).expect("a sound message");
    }
    reception
}

/// What `message` is refused with, after `before`.
fn refusal(before: Vec<Message>, message: Message) -> String {
    let mut reception = after(before);
    let error = reception.apply(message).expect_err("refused");
    assert!(error.is::<BadMessage>(), "{error:#} is no BadMessage");
    format!("{error:#}")
}

#[test]
fn a_sound_frame_is_received_to_its_end() {
    let mut reception = after(vec![Message::FrameStart(start(3))]);
    for message in every_pixel(3) {
        assert_eq!(reception.apply(message).unwrap(), Update::Pixels);
    }
    assert_eq!(
        reception.apply(Message::Progress(progress(3))).unwrap(),
        Update::Progress
    );
    assert!(matches!(reception.apply(done(3)).unwrap(), Update::Done(_)));
    // Stale messages of older epochs are dropped, not refused.
    assert_eq!(reception.apply(batch(2, 0, 0, 1)).unwrap(), Update::Pixels);
    assert_eq!(
        reception.apply(Message::Progress(progress(1))).unwrap(),
        Update::Nothing
    );
    assert_eq!(reception.apply(done(0)).unwrap(), Update::Nothing);
    assert!(reception.frame.as_ref().unwrap().is_complete());
}

#[test]
fn every_hostile_message_is_refused_by_name() {
    let started = || vec![Message::FrameStart(start(3))];
    let start_with = |edit: &dyn Fn(&mut protocol::FrameStart)| {
        let mut s = start(3);
        edit(&mut s);
        Message::FrameStart(s)
    };
    let progress_with = |edit: &dyn Fn(&mut Progress)| {
        let mut p = progress(3);
        edit(&mut p);
        Message::Progress(p)
    };
    let share = slots().rays_of(1) as u32;
    let cases: Vec<(Vec<Message>, Message, &str)> = vec![
        // Nothing of a frame before its start.
        (
            vec![],
            batch(0, 0, 0, 1),
            "pixels arrived before any frame start",
        ),
        (
            vec![],
            Message::Progress(progress(0)),
            "progress arrived before any frame start",
        ),
        (vec![], done(0), "frame done arrived before any frame start"),
        // Frame starts.
        (
            vec![],
            start_with(&|s| (s.view.width, s.view.height) = (u32::MAX, u32::MAX)),
            "frame start: view: image size 4294967295x4294967295",
        ),
        (
            vec![],
            start_with(&|s| s.view.width = 0),
            "frame start: view: image size 0x7",
        ),
        (
            vec![],
            start_with(&|s| s.view.camera.eye = [f64::NAN; 3]),
            "frame start: view:",
        ),
        (
            vec![],
            start_with(&|s| s.render_ranks = 0),
            "frame start: render_ranks is 0",
        ),
        (
            vec![],
            start_with(&|s| s.render_ranks = u32::MAX),
            "frame start: render_ranks 4294967295 exceeds",
        ),
        (
            vec![],
            start_with(&|s| s.render_ranks = 3),
            "frame start: render_ranks 3 but the welcome said 2",
        ),
        (
            vec![],
            start_with(&|s| s.selector = Selector::Best),
            "frame start: selector is `best`",
        ),
        (
            vec![],
            start_with(&|s| s.rendering.shading.saturation = f64::NAN),
            "frame start: rendering: shading.saturation",
        ),
        (
            started(),
            Message::FrameStart(start(3)),
            "frame start: epoch 3 after epoch 3",
        ),
        (started(), Message::FrameStart(start(1)), "epochs only grow"),
        // Pixels.
        (
            started(),
            batch(4, 0, 0, 1),
            "pixels: epoch 4 is ahead of the frame's epoch 3",
        ),
        (
            started(),
            batch(3, 2, 0, 1),
            "pixels: rank 2 but the frame has 2 render ranks",
        ),
        (
            started(),
            batch(3, u32::MAX, 0, 1),
            "pixels: rank 4294967295",
        ),
        (
            started(),
            batch(3, 0, u32::MAX, 1),
            "first_slot 4294967295 and count 1 reach past",
        ),
        (started(), batch(3, 1, share, 1), "reach past the rank's"),
        (
            started(),
            batch(3, 1, 1, share as usize),
            "reach past the rank's",
        ),
        (
            started(),
            Message::Pixels(PixelBatch {
                epoch: 3,
                rank: 0,
                first_slot: 0,
                format: PixelFormat::Rgba8Float,
                rgba: vec![0; 20],
            }),
            "pixels: format Rgba8Float but the frame's format is Rgba8",
        ),
        // Progress.
        (
            started(),
            progress_with(&|p| p.rank_done = vec![0; 1_000_000]),
            "progress: rank_done has 1000000 entries but the frame has 2 render ranks",
        ),
        (
            started(),
            progress_with(&|p| p.rays_per_second = f64::NAN),
            "progress: rays_per_second NaN is not a finite number",
        ),
        (
            started(),
            progress_with(&|p| p.done = 85),
            "progress: done 85 exceeds total 84",
        ),
        (
            started(),
            progress_with(&|p| p.total = u64::MAX),
            "progress: total 18446744073709551615",
        ),
        (
            started(),
            progress_with(&|p| p.rank_done[0] = u64::MAX),
            "progress: rank_done[0]",
        ),
        (
            started(),
            progress_with(&|p| p.epoch = 4),
            "progress: epoch 4 is ahead",
        ),
        // Frame done.
        (started(), done(4), "frame done: epoch 4 is ahead"),
        (
            started(),
            done(3),
            "frame done: frame 3 is done, the relay says, but 0 of 84",
        ),
        (
            [started(), every_pixel(3)].concat(),
            Message::FrameDone(FrameDone {
                epoch: 3,
                pixels: u64::MAX,
                elapsed_ms: 1,
            }),
            "frame done: pixels 18446744073709551615 but the frame has 84",
        ),
        // What only a viewer sends, or only a handshake.
        (
            started(),
            Message::Welcome(welcome(2)),
            "unexpected welcome",
        ),
        (
            started(),
            Message::Hello(protocol::Hello {
                protocol_version: PROTOCOL_VERSION,
                token: "x".repeat(1000),
                client: String::new(),
            }),
            "unexpected hello",
        ),
    ];
    for (before, message, named) in cases {
        let error = refusal(before, message);
        assert!(
            error.starts_with("the relay sent a bad message: "),
            "{error}"
        );
        assert!(error.contains(named), "{error:?} lacks {named:?}");
        assert!(error.len() < 300, "a long error: {error}");
    }
    // The relay's own error is its report, not a bad message.
    let mut reception = after(started());
    let error = reception
        .apply(Message::Error(ErrorMessage {
            code: ErrorCode::BadView,
            message: "view change refused".into(),
        }))
        .unwrap_err();
    assert!(!error.is::<BadMessage>());
}

#[test]
fn a_new_connection_starts_with_a_frame_start_of_any_epoch() {
    let mut reception = after([vec![Message::FrameStart(start(7))], every_pixel(7)].concat());
    reception.connected(2);
    // The old frame stays shown, but takes nothing from the new connection.
    let error = reception.apply(batch(7, 0, 0, 1)).unwrap_err();
    assert!(format!("{error}").contains("pixels arrived before any frame start"));
    assert!(reception.frame.as_ref().unwrap().is_complete());
    // A restarted relay counts epochs from 0 again.
    assert_eq!(
        reception.apply(Message::FrameStart(start(0))).unwrap(),
        Update::NewFrame
    );
    assert_eq!(reception.frame.as_ref().unwrap().done, 0);
    reception.connected(3);
    let error = reception.apply(Message::FrameStart(start(1))).unwrap_err();
    assert!(format!("{error}").contains("render_ranks 2 but the welcome said 3"));
}

/// A stand-in relay on loopback, on a thread of its own: takes one
/// viewer's magic and hello, sends `messages`, then waits until the viewer
/// hangs up. Its address.
pub(crate) fn fake_relay(messages: Vec<Message>) -> String {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let address = listener.local_addr().unwrap().to_string();
    listener.set_nonblocking(true).unwrap();
    std::thread::spawn(move || {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        runtime.block_on(async move {
            let listener = tokio::net::TcpListener::from_std(listener).unwrap();
            let (stream, _) = listener.accept().await.unwrap();
            let (reader, writer) = stream.into_split();
            let (mut reader, mut writer) = (FrameReader::new(reader), FrameWriter::new(writer));
            reader.read_magic().await.unwrap();
            assert!(matches!(
                reader.read_message().await,
                Ok(Some(Message::Hello(_)))
            ));
            for message in &messages {
                let _ = writer.queue(message);
            }
            // The viewer may hang up on a bad message before it read all.
            let _ = writer.flush().await;
            while let Ok(Some(_)) = reader.read_message().await {}
        });
    });
    address
}

#[tokio::test(flavor = "current_thread")]
async fn a_bad_welcome_is_refused_by_name() {
    let hostile = [
        (welcome(0), "welcome: render_ranks is 0"),
        (
            welcome(u32::MAX),
            "welcome: render_ranks 4294967295 exceeds",
        ),
        (
            Welcome {
                protocol_version: PROTOCOL_VERSION + 1,
                ..welcome(2)
            },
            "welcome: protocol_version",
        ),
        (
            Welcome {
                dataset: Some(protocol::DatasetFacts {
                    histogram: vec![1; 100_000],
                    ..Default::default()
                }),
                ..welcome(2)
            },
            "welcome: dataset.histogram has 100000 bins",
        ),
        (
            Welcome {
                dataset: Some(protocol::DatasetFacts {
                    value_range: [2.0, 1.0],
                    ..Default::default()
                }),
                ..welcome(2)
            },
            "welcome: dataset.value_range [2, 1]",
        ),
        // JSON has no NaN: serde writes null, which is malformed here.
        (
            Welcome {
                dataset: Some(protocol::DatasetFacts {
                    value_range: [f64::NAN, 1.0],
                    ..Default::default()
                }),
                ..welcome(2)
            },
            "the answer to the hello: malformed welcome message",
        ),
    ];
    for (welcome, named) in hostile {
        let address = fake_relay(vec![Message::Welcome(welcome)]);
        let error = match connect(&address, "token", Duration::from_secs(10)).await {
            Ok(_) => panic!("a bad welcome was taken"),
            Err(error) => error,
        };
        assert!(error.is::<BadMessage>(), "{error:#}");
        let error = format!("{error:#}");
        assert!(error.contains(named), "{error:?} lacks {named:?}");
    }
    let address = fake_relay(vec![Message::Welcome(welcome(2))]);
    let connection = connect(&address, "token", Duration::from_secs(10))
        .await
        .unwrap();
    assert_eq!(connection.welcome.render_ranks, 2);
}
