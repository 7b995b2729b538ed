//! `sgrid info` of a volume file (NRRD or NIfTI): its voxels, sample type,
//! value range, spacing, world box and how its affine placed it.

use sparse_grid::volume::{Limits, Volume};
use std::path::Path;

pub fn info(path: &Path) -> Result<(), String> {
    let volume = Volume::read_any_within(path, &Limits::default()).map_err(|e| e.to_string())?;
    let [x, y, z] = volume.dims;
    let (low, high) = volume.value_range();
    let bounds = volume.world_bounds();
    println!("{}", path.display());
    println!(
        "  volume     {x} x {y} x {z} voxels of {}",
        volume.sample_type()
    );
    println!("  values     {low:.6e} .. {high:.6e}");
    println!("  spacing    {:?}", volume.spacing);
    println!(
        "  world box  {:?} .. {:?} (the voxels' cells)",
        bounds.min, bounds.max
    );
    match &volume.orientation {
        Some(o) => println!(
            "  axes       {} (the file's {} reoriented, from its {}; oblique by {:.3} degrees)",
            o.axes, o.file_axes, o.source, o.obliquity_degrees
        ),
        None => println!("  axes       as stored (the file gives no orientation)"),
    }
    for note in volume.notes() {
        println!("  note       {note}");
    }
    Ok(())
}
