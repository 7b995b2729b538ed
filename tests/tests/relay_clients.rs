//! The relay against real clients over real sockets: good ones, bad ones
//! and view changes, with the MPI job behind it.

mod common;

use common::{exchange, hello, next, receive_frame, refusal, view, TIMEOUT};
use protocol::frame::MAGIC;
use protocol::{Camera, ErrorCode, Message, View, PROTOCOL_VERSION};
use sparsecast_tests::{digest, Image, Job, JobSpec};
use viewer::client::{connect, Reception, Update};

#[tokio::test(flavor = "current_thread")]
async fn bad_clients_get_clear_errors_while_a_good_client_is_served() {
    let mut job = Job::start(&JobSpec::default()).unwrap();
    let mut good = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();

    let (code, message) = refusal(&exchange(
        &job.address,
        b"GET / HTTP/1.1\r\nHost: x\r\n\r\n",
    ));
    assert_eq!(code, ErrorCode::BadMagic);
    assert!(message.contains("not a sparsecast peer"), "{message}");

    let (code, message) = refusal(&exchange(
        &job.address,
        &hello(PROTOCOL_VERSION + 98, &job.token()),
    ));
    assert_eq!(code, ErrorCode::VersionMismatch);
    assert!(
        message.contains(&format!("version {}", PROTOCOL_VERSION + 98)),
        "{message}"
    );
    assert!(message.contains("update the relay"), "{message}");

    let (code, _) = refusal(&exchange(
        &job.address,
        &hello(PROTOCOL_VERSION, "not-the-token"),
    ));
    assert_eq!(code, ErrorCode::BadToken);

    let mut garbage_after_magic = MAGIC.to_vec();
    garbage_after_magic.extend_from_slice(&[0, 0, 0, 3, 200, 1, 2]);
    let (code, message) = refusal(&exchange(&job.address, &garbage_after_magic));
    assert_eq!(code, ErrorCode::Malformed);
    assert!(message.contains("unknown message kind 200"), "{message}");

    // A rendering no rank could do is refused by name, before any rank
    // sees it; the job goes on.
    let mut careless = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
    let mut rendering = protocol::Rendering::default();
    rendering.shading.mode = protocol::rendering::Mode::Volume;
    let change = protocol::ViewChange {
        view: view([2.0, 1.0, 2.0], 64),
        rendering: Some(rendering),
    };
    careless.send_change(change).await.unwrap();
    let message = loop {
        if let Message::Error(error) = next(&mut careless).await {
            assert_eq!(error.code, ErrorCode::BadView);
            break error.message;
        }
    };
    assert!(
        message.contains("rendering refused: shading.transfer is empty"),
        "{message}"
    );

    let frame = receive_frame(&mut good, &mut Reception::default(), 0).await;
    assert_eq!((frame.width, frame.height), (256, 256));
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
}

#[tokio::test(flavor = "current_thread")]
async fn a_view_change_mid_frame_yields_the_new_view_with_no_old_pixel() {
    let mut job = Job::start(&JobSpec::default()).unwrap();
    let mut client = connect(&job.address, &job.token(), TIMEOUT).await.unwrap();
    let mut reception = Reception::default();
    // Let the default frame get under way, but not finish.
    loop {
        reception.apply(next(&mut client).await).unwrap();
        let frame = reception.frame.as_ref().unwrap();
        if frame.fraction_done() > 0.02 {
            assert!(
                !frame.is_complete(),
                "the first frame finished before the test could interrupt it"
            );
            break;
        }
    }
    let old_epoch = reception.frame.as_ref().unwrap().epoch();
    let new_view = View {
        camera: Camera {
            eye: [0.5, 3.0, 0.6],
            target: [0.5, 0.5, 0.5],
            up: [0.0, 0.0, 1.0],
            vertical_fov_deg: 30.0,
            orthographic_height: None,
        },
        width: 96,
        height: 80,
        pixel_format: Default::default(),
    };
    client.send_view(new_view).await.unwrap();

    // Every message after the new frame start must belong to the new epoch.
    let mut new_epoch = None;
    loop {
        let message = next(&mut client).await;
        match (&message, new_epoch) {
            (Message::FrameStart(start), _) => {
                assert_eq!(start.view, new_view);
                assert!(start.epoch > old_epoch);
                new_epoch = Some(start.epoch);
            }
            (Message::Pixels(batch), Some(epoch)) => {
                assert_eq!(batch.epoch, epoch, "a stale pixel batch")
            }
            (Message::Progress(p), Some(epoch)) => assert_eq!(p.epoch, epoch),
            (Message::FrameDone(done), Some(epoch)) => assert_eq!(done.epoch, epoch),
            _ => {}
        }
        if let Update::Done(_) = reception.apply(message).unwrap() {
            break;
        }
    }
    let frame = reception.frame.as_ref().unwrap();
    assert_eq!(frame.start.view, new_view);
    let interrupted = Image {
        width: 96,
        height: 80,
        rgba: frame.rgba.clone(),
    };

    // The same view rendered from scratch as another epoch is identical.
    client.send_view(new_view).await.unwrap();
    let fresh = receive_frame(&mut client, &mut reception, new_epoch.unwrap() + 1).await;
    assert!(
        fresh == interrupted,
        "the interrupted frame differs from a fresh render of the same view"
    );
    insta::assert_snapshot!("view_change_final_frame", digest(&fresh));
    assert!(job.stop().unwrap().success(), "{}", job.stderr());
}
