use super::*;
use protocol::assemble::{Applied, FrameAssembler};
use protocol::Camera;

fn view(width: u32, height: u32) -> View {
    View {
        camera: Camera {
            eye: [2.0, 2.0, 2.0],
            target: [0.5; 3],
            up: [0.0, 1.0, 0.0],
            vertical_fov_deg: 30.0,
            orthographic_height: None,
        },
        width,
        height,
        pixel_format: Default::default(),
    }
}

fn batch(epoch: u64, rank: u32, first_slot: u32, count: u32) -> PixelBatch {
    PixelBatch {
        epoch,
        rank,
        first_slot,
        format: protocol::PixelFormat::Rgba8,
        rgba: (0..count * 4).map(|k| (k + rank * 7) as u8).collect(),
    }
}

#[test]
fn stale_batches_are_dropped_and_gaps_refused() {
    let store = FrameStore::new(3, view(4, 4), Rendering::default(), 2);
    assert_eq!(store.accept(0, &batch(2, 0, 0, 2)), Ok(false));
    assert_eq!(store.accept(0, &batch(3, 0, 0, 2)), Ok(true));
    assert!(store
        .accept(0, &batch(3, 0, 5, 1))
        .unwrap_err()
        .contains("slot 5"));
    assert!(store
        .accept(1, &batch(3, 0, 0, 1))
        .unwrap_err()
        .contains("labelled"));
    assert!(store
        .accept(1, &batch(3, 1, 0, 9))
        .unwrap_err()
        .contains("more than its 8"));
}

#[test]
fn a_batch_in_another_pixel_format_than_the_frames_is_refused() {
    let store = FrameStore::new(1, view(4, 4), Rendering::default(), 1);
    let mut float = batch(1, 0, 0, 1);
    float.format = protocol::PixelFormat::Rgba8Float;
    float.rgba = vec![0; 20];
    let error = store.accept(0, &float).unwrap_err();
    assert!(
        error.contains("Rgba8Float pixels for a Rgba8 frame"),
        "{error}"
    );
}

#[test]
fn a_slow_client_gets_everything_in_bounded_pieces_and_one_frame_done() {
    let store = FrameStore::new(1, view(10, 7), Rendering::default(), 3);
    let slots = store.lock().slots.clone();
    for rank in 0..3 {
        let rays = slots.rays_of(rank) as u32;
        store.accept(rank, &batch(1, rank, 0, rays / 2)).unwrap();
        store
            .accept(rank, &batch(1, rank, rays / 2, rays - rays / 2))
            .unwrap();
    }
    let mut cursor = ClientCursor::default();
    let mut assembler: Option<FrameAssembler> = None;
    let mut frame_done = 0;
    loop {
        let mut out = Vec::new();
        let more = cursor.collect(&store.lock(), 40, &mut out);
        let pixel_bytes: usize = out
            .iter()
            .map(|m| {
                if let Message::Pixels(b) = m {
                    b.rgba.len()
                } else {
                    0
                }
            })
            .sum();
        assert!(pixel_bytes <= 40);
        for message in out {
            match message {
                Message::FrameStart(start) => assembler = Some(FrameAssembler::new(start)),
                Message::Pixels(b) => {
                    assert_eq!(assembler.as_mut().unwrap().apply(&b), Ok(Applied::Stored))
                }
                Message::FrameDone(_) => frame_done += 1,
                _ => {}
            }
        }
        if !more {
            break;
        }
    }
    assert_eq!(frame_done, 1);
    assert!(assembler.unwrap().is_complete());
}

#[test]
fn a_new_epoch_restarts_the_client_with_a_frame_start() {
    let store = FrameStore::new(1, view(4, 4), Rendering::default(), 1);
    store.accept(0, &batch(1, 0, 0, 5)).unwrap();
    let mut cursor = ClientCursor::default();
    let mut out = Vec::new();
    cursor.collect(&store.lock(), 1 << 20, &mut out);
    let slots = protocol::order::Slots::new(3, 3, 1, protocol::order::Selector::Best);
    store.begin(2, view(3, 3), Rendering::default(), slots);
    out.clear();
    cursor.collect(&store.lock(), 1 << 20, &mut out);
    assert!(matches!(&out[..], [Message::FrameStart(s)] if s.epoch == 2 && s.view.width == 3));
}

#[test]
fn the_last_progress_of_a_frame_is_never_rate_limited() {
    let store = FrameStore::new(1, view(4, 2), Rendering::default(), 1);
    let mut cursor = ClientCursor::default();
    let mut out = Vec::new();
    store.accept(0, &batch(1, 0, 0, 3)).unwrap();
    cursor.collect(&store.lock(), 1 << 20, &mut out);
    store.accept(0, &batch(1, 0, 3, 5)).unwrap();
    out.clear();
    // Well within PROGRESS_INTERVAL of the first progress message.
    cursor.collect(&store.lock(), 1 << 20, &mut out);
    let last = out
        .iter()
        .filter_map(|m| {
            if let Message::Progress(p) = m {
                Some(p.done)
            } else {
                None
            }
        })
        .next_back();
    assert_eq!(last, Some(8));
}
