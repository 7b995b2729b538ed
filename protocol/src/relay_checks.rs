//! What a relay sends, checked before a client allocates or indexes
//! anything by it. The relay checks what viewers send it
//! ([`crate::View::validate`], [`crate::Rendering::validate`]); this is the
//! other direction: a wrong or hostile relay gets its message refused by
//! name (the message and the field), never a panic, an out-of-range index
//! or an allocation of its choosing. [`crate::assemble::FrameAssembler`]
//! applies the frame start and pixel checks itself; a client applies the
//! others as each message arrives.
//!
//! Every message of a frame follows its frame start on the same
//! connection (a relay's cursor restarts with one whenever the epoch
//! changes), so a message of a newer epoch than the current frame's is
//! refused, while an older one is only stale.

use crate::message::{FrameDone, FrameStart, PixelBatch, PixelFormat, Progress, Welcome};
use crate::order::{Selector, Slots};
use crate::rendering::reduction::MAX_AXES;
use crate::scene_file::DataSource;
use crate::PROTOCOL_VERSION;

/// Most render ranks a frame may have: more than any job runs, few enough
/// that per-rank tables (a progress report, the status strip) stay small.
pub const MAX_RENDER_RANKS: u32 = 65536;

/// Most bins in a welcome's histogram (a relay sends
/// [`crate::HISTOGRAM_BINS`]).
pub const MAX_HISTOGRAM_BINS: usize = 4096;

fn check_ranks(message: &str, ranks: u32) -> Result<(), String> {
    if ranks == 0 {
        return Err(format!(
            "{message}: render_ranks is 0, but a frame needs at least 1 render rank"
        ));
    }
    if ranks > MAX_RENDER_RANKS {
        return Err(format!(
            "{message}: render_ranks {ranks} exceeds the limit of {MAX_RENDER_RANKS}"
        ));
    }
    Ok(())
}

/// Why a welcome cannot be trusted, naming the field.
pub fn check_welcome(welcome: &Welcome) -> Result<(), String> {
    if welcome.protocol_version != PROTOCOL_VERSION {
        return Err(format!(
            "welcome: protocol_version {} but this client speaks version {PROTOCOL_VERSION}",
            welcome.protocol_version
        ));
    }
    check_ranks("welcome", welcome.render_ranks)?;
    if let Some(facts) = &welcome.dataset {
        let bins = facts.histogram.len();
        if bins > MAX_HISTOGRAM_BINS {
            return Err(format!(
                "welcome: dataset.histogram has {bins} bins, more than the {MAX_HISTOGRAM_BINS} allowed"
            ));
        }
        let [low, high] = facts.value_range;
        if !(low.is_finite() && high.is_finite() && low <= high) {
            return Err(format!(
                "welcome: dataset.value_range [{low}, {high}] is not a finite range from low to high"
            ));
        }
        if let Some(world) = &facts.world_box {
            world
                .validate()
                .map_err(|e| format!("welcome: dataset.{e}"))?;
        }
        if let Some(source) = &facts.source {
            check_source(source)?;
        }
        check_dimensions("welcome: dataset.dimensions", facts.dimensions)?;
        if let Some(axes) = &facts.axes {
            if !is_anatomical(axes) {
                return Err(format!(
                    "welcome: dataset.axes is {:?}, not three of R/L, A/P and S/I",
                    crate::frame::truncated(axes, 16)
                ));
            }
        }
        if let Some(fitted) = &facts.fitted {
            check_fitted(fitted)?;
        }
    }
    Ok(())
}

/// A Welcome's fitted settings: exposures that are positive numbers, and
/// a transfer function and surfaces that a rendering may have (bounded in
/// number, finite, sorted), each named if it is not.
fn check_fitted(fitted: &crate::message::Fitted) -> Result<(), String> {
    for (mode, k) in [("xray", fitted.xray_exposure), ("mip", fitted.mip_exposure)] {
        if !(k.is_finite() && k > 0.0) {
            return Err(format!(
                "welcome: dataset.fitted.{mode}_exposure is {k}, not a positive number"
            ));
        }
    }
    if !fitted.transfer.is_empty() {
        crate::rendering::transfer::validate(&fitted.transfer)
            .map_err(|e| format!("welcome: dataset.fitted.transfer: {e}"))?;
    }
    crate::rendering::validate_isosurfaces(&fitted.isosurfaces)
        .map_err(|e| format!("welcome: dataset.fitted.isosurfaces: {e}"))
}

/// Three letters naming where x, y and z point: one of R/L, one of A/P
/// and one of S/I, in any order.
pub fn is_anatomical(axes: &str) -> bool {
    let letters: Vec<char> = axes.chars().collect();
    letters.len() == 3
        && ["RL", "AP", "SI"]
            .iter()
            .all(|pair| letters.iter().filter(|c| pair.contains(**c)).count() == 1)
}

/// A dataset has 3 to [`MAX_AXES`] axes.
fn check_dimensions(field: &str, dimensions: u32) -> Result<(), String> {
    match (3..=MAX_AXES as u32).contains(&dimensions) {
        true => Ok(()),
        false => Err(format!("{field} is {dimensions}, not 3 to {MAX_AXES}")),
    }
}

/// Longest function or basis name in a welcome's data source, in bytes.
pub const MAX_NAME_LEN: usize = 64;

/// Longest grid file path in a welcome's data source, in bytes.
pub const MAX_PATH_LEN: usize = 4096;

/// A data source is one a scene file can name: a function and its level
/// (and maybe a basis), or an absolute grid file path alone; names and the
/// path bounded, since a viewer writes them into files and its status.
fn check_source(source: &DataSource) -> Result<(), String> {
    let names = [("function", &source.function), ("basis", &source.basis)];
    for (field, name) in names {
        if let Some(name) = name {
            if name.len() > MAX_NAME_LEN || name.chars().any(char::is_control) {
                return Err(format!(
                    "welcome: dataset.source.{field} is longer than {MAX_NAME_LEN} bytes or holds control characters"
                ));
            }
        }
    }
    if let Some(dimensions) = source.dimensions {
        check_dimensions("welcome: dataset.source.dimensions", dimensions)?;
    }
    match (&source.function, source.level, &source.dataset) {
        (Some(_), Some(_), None) => Ok(()),
        (None, None, Some(path)) if source.basis.is_none() && source.dimensions.is_none() => {
            let bytes = path.as_os_str().len();
            if bytes > MAX_PATH_LEN {
                return Err(format!(
                    "welcome: dataset.source.dataset is {bytes} bytes long, more than {MAX_PATH_LEN}"
                ));
            }
            if !path.is_absolute() {
                return Err(format!(
                    "welcome: dataset.source.dataset {:?} is not an absolute path",
                    crate::frame::truncated(&path.to_string_lossy(), 160)
                ));
            }
            Ok(())
        }
        _ => Err(
            "welcome: dataset.source names neither a function with its level nor a grid file alone"
                .into(),
        ),
    }
}

/// Why a frame start cannot be assembled, naming the field: checked before
/// anything is allocated for its image.
pub fn check_frame_start(start: &FrameStart) -> Result<(), String> {
    start
        .view
        .validate()
        .map_err(|e| format!("frame start: view: {e}"))?;
    let pixels = start.view.pixels();
    // The order numbers pixels with u32 (View::validate's limit keeps far
    // below; this does not rely on it).
    if pixels > u32::MAX as u64 {
        return Err(format!(
            "frame start: view of {}x{} has {pixels} pixels, more than a frame can number",
            start.view.width, start.view.height
        ));
    }
    check_ranks("frame start", start.render_ranks)?;
    // A rank's slots are numbered by a batch's u32 first_slot.
    let per_rank = pixels.div_ceil(start.render_ranks as u64);
    if per_rank > u32::MAX as u64 {
        return Err(format!(
            "frame start: {pixels} pixels over render_ranks {} give a rank {per_rank} rays, more than a batch can number",
            start.render_ranks
        ));
    }
    // The welcome gave the dimension; a reduction must at least be one of
    // its own length, within the bound.
    let axes = start
        .rendering
        .reduction
        .as_ref()
        .map_or(3, |r| r.axes.len());
    check_dimensions("frame start: rendering.reduction's axes", axes as u32)?;
    start
        .rendering
        .validate_for(axes)
        .map_err(|e| format!("frame start: rendering: {e}"))?;
    if start.selector == Selector::Best {
        return Err(
            "frame start: selector is `best`, which a relay resolves before it sends a frame start"
                .into(),
        );
    }
    Ok(())
}

/// Whether a message of `epoch` belongs to the frame of `frame_epoch`
/// (`Ok(true)`) or is stale (`Ok(false)`); one of a newer epoch is an error,
/// since no frame start announced it.
pub fn check_epoch(message: &str, epoch: u64, frame_epoch: u64) -> Result<bool, String> {
    if epoch > frame_epoch {
        return Err(format!(
            "{message}: epoch {epoch} is ahead of the frame's epoch {frame_epoch}, which no frame start announced"
        ));
    }
    Ok(epoch == frame_epoch)
}

/// Why a batch of the current epoch does not fit the frame of `format`
/// whose assignment is `slots`: the wrong format, a byte count that is no
/// whole number of pixels, a rank out of range, or slots past the rank's
/// share. Its slots are then all within the rank's share, so each has an
/// order position.
pub fn check_batch(batch: &PixelBatch, format: PixelFormat, slots: &Slots) -> Result<(), String> {
    if batch.format != format {
        return Err(format!(
            "pixels: format {:?} but the frame's format is {format:?}",
            batch.format
        ));
    }
    let size = format.bytes_per_pixel();
    let bytes = batch.rgba.len();
    if !bytes.is_multiple_of(size) {
        return Err(format!(
            "pixels: {bytes} bytes are not a whole number of {size}-byte pixels"
        ));
    }
    if batch.rank >= slots.ranks {
        return Err(format!(
            "pixels: rank {} but the frame has {} render ranks (0 to {})",
            batch.rank,
            slots.ranks,
            slots.ranks - 1
        ));
    }
    let first = batch.first_slot as u64;
    let count = (bytes / size) as u64;
    let share = slots.rays_of(batch.rank);
    match first.checked_add(count) {
        Some(end) if end <= share => Ok(()),
        _ => Err(format!(
            "pixels: rank {} first_slot {first} and count {count} reach past the rank's {share} rays",
            batch.rank
        )),
    }
}

/// Why a progress report of the current frame (assignment `slots`) is
/// inconsistent with it, naming the field.
pub fn check_progress(progress: &Progress, slots: &Slots) -> Result<(), String> {
    if progress.total != slots.pixels {
        return Err(format!(
            "progress: total {} but the frame has {} pixels",
            progress.total, slots.pixels
        ));
    }
    if progress.done > progress.total {
        return Err(format!(
            "progress: done {} exceeds total {}",
            progress.done, progress.total
        ));
    }
    if progress.rank_done.len() != slots.ranks as usize {
        return Err(format!(
            "progress: rank_done has {} entries but the frame has {} render ranks",
            progress.rank_done.len(),
            slots.ranks
        ));
    }
    for (rank, &done) in (0u32..).zip(&progress.rank_done) {
        let share = slots.rays_of(rank);
        if done > share {
            return Err(format!(
                "progress: rank_done[{rank}] is {done}, more than the rank's {share} rays"
            ));
        }
    }
    if !(progress.rays_per_second >= 0.0 && progress.rays_per_second.is_finite()) {
        return Err(format!(
            "progress: rays_per_second {} is not a finite number >= 0",
            progress.rays_per_second
        ));
    }
    Ok(())
}

/// Why the end of the current frame of `pixels` pixels is wrong; that all
/// of them arrived is for the assembler to say.
pub fn check_frame_done(done: &FrameDone, pixels: u64) -> Result<(), String> {
    if done.pixels != pixels {
        return Err(format!(
            "frame done: pixels {} but the frame has {pixels}",
            done.pixels
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests;
