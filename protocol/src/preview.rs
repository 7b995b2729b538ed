//! Preview reconstruction: an image from whatever pixels have arrived so far.
//!
//! The order renders coarse grids first, so early pixels are the corners of
//! aligned `2^k x 2^k` blocks. [`pull_push`] fills the rest by normalized
//! convolution on a pyramid (Gortler et al., "The Lumigraph", 1996): *pull*
//! averages the known pixels into coarser levels with their weights, *push*
//! blends each level's known pixels with the bilinear interpolation of the
//! level above. The pyramid is vertex-centred (node `X` of a level sits on
//! pixel `2X` of the level below), so a complete coarse grid comes out as
//! exactly its bilinear interpolation, with no half-block shift; partial
//! finer levels add their pixels where they are. Received pixels are kept
//! exactly. [`nearest_fill`] is the simple fill it is measured against.

/// How to fill the pixels not yet received.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Fill {
    /// Copy the nearest received corner of a coarser block.
    Nearest,
    /// Pull-push bilinear reconstruction.
    #[default]
    PullPush,
    /// Leave missing pixels as they are (transparent black).
    None,
}

/// Fills with `fill`; `rgba` is RGBA8 row-major, `received` one flag per pixel.
pub fn reconstruct(fill: Fill, width: u32, height: u32, rgba: &[u8], received: &[bool]) -> Vec<u8> {
    match fill {
        Fill::Nearest => nearest_fill(width, height, rgba, received),
        Fill::PullPush => pull_push(width, height, rgba, received),
        Fill::None => rgba.to_vec(),
    }
}

/// Every missing pixel takes the colour of the top-left corner of the
/// smallest aligned `2^k x 2^k` block around it whose corner has arrived.
pub fn nearest_fill(width: u32, height: u32, rgba: &[u8], received: &[bool]) -> Vec<u8> {
    let mut out = rgba.to_vec();
    for y in 0..height {
        for x in 0..width {
            let pixel = (y * width + x) as usize;
            if received[pixel] {
                continue;
            }
            let anchor = (1..32)
                .map(|k| {
                    let mask = !((1u32 << k) - 1);
                    ((y & mask) * width + (x & mask)) as usize
                })
                .find(|&anchor| received[anchor]);
            if let Some(anchor) = anchor {
                out.copy_within(anchor * 4..anchor * 4 + 4, pixel * 4);
            }
        }
    }
    out
}

/// One pyramid level: premultiplied-by-weight colour sums and weights.
struct Level {
    width: usize,
    height: usize,
    colour: Vec<[f32; 4]>,
    weight: Vec<f32>,
}

impl Level {
    fn at(&self, x: usize, y: usize) -> usize {
        y * self.width + x
    }

    /// The next coarser level: node (X, Y) gathers the 3 x 3 neighbourhood
    /// of pixel (2X, 2Y) with the tent weights 1 (centre), 1/2, 1/4.
    fn pull(&self) -> Level {
        let (width, height) = (self.width.div_ceil(2), self.height.div_ceil(2));
        let mut coarse = Level {
            width,
            height,
            colour: vec![[0.0; 4]; width * height],
            weight: vec![0.0; width * height],
        };
        for cy in 0..height {
            for cx in 0..width {
                let (mut sum, mut weight) = ([0.0f32; 4], 0.0f32);
                for (fy, ky) in tent(2 * cy, self.height) {
                    for (fx, kx) in tent(2 * cx, self.width) {
                        let fine = self.at(fx, fy);
                        let w = kx * ky * self.weight[fine];
                        if w > 0.0 {
                            for (s, c) in sum.iter_mut().zip(self.colour[fine]) {
                                *s += w * c;
                            }
                            weight += w;
                        }
                    }
                }
                let node = coarse.at(cx, cy);
                if weight > 0.0 {
                    coarse.colour[node] = sum.map(|s| s / weight);
                    coarse.weight[node] = weight.min(1.0);
                }
            }
        }
        coarse
    }

    /// Blends this level's own colour with the bilinear interpolation of the
    /// (already complete) coarser level, by this level's weights.
    fn push(&mut self, coarse: &Level) {
        for y in 0..self.height {
            for x in 0..self.width {
                let pixel = self.at(x, y);
                let own = self.weight[pixel];
                if own >= 1.0 {
                    continue;
                }
                let mut interpolated = [0.0f32; 4];
                for (cy, ky) in bilinear(y, coarse.height) {
                    for (cx, kx) in bilinear(x, coarse.width) {
                        let c = coarse.colour[coarse.at(cx, cy)];
                        for (i, v) in interpolated.iter_mut().zip(c) {
                            *i += kx * ky * v;
                        }
                    }
                }
                let colour = &mut self.colour[pixel];
                for (c, i) in colour.iter_mut().zip(interpolated) {
                    *c = own * *c + (1.0 - own) * i;
                }
                self.weight[pixel] = 1.0;
            }
        }
    }
}

/// Fine neighbours of fine index `centre` (= 2X) with tent weights, clipped.
fn tent(centre: usize, len: usize) -> impl Iterator<Item = (usize, f32)> {
    [(-1i64, 0.5f32), (0, 1.0), (1, 0.5)]
        .into_iter()
        .map(move |(d, k)| (centre as i64 + d, k))
        .filter(move |&(i, _)| i >= 0 && (i as usize) < len)
        .map(|(i, k)| (i as usize, k))
}

/// Coarse nodes around fine index `i` with linear weights: node i/2 for
/// even `i`; nodes (i-1)/2 and (i+1)/2 for odd `i` (only the first past the
/// end of the coarse level).
fn bilinear(i: usize, coarse_len: usize) -> Vec<(usize, f32)> {
    if i.is_multiple_of(2) {
        vec![(i / 2, 1.0)]
    } else if i.div_ceil(2) < coarse_len {
        vec![(i / 2, 0.5), (i.div_ceil(2), 0.5)]
    } else {
        vec![(i / 2, 1.0)]
    }
}

/// Pull-push reconstruction; the output keeps every received pixel exactly.
/// With nothing received the image stays as it is.
pub fn pull_push(width: u32, height: u32, rgba: &[u8], received: &[bool]) -> Vec<u8> {
    let (width, height) = (width as usize, height as usize);
    if !received.iter().any(|&r| r) {
        return rgba.to_vec();
    }
    let finest = Level {
        width,
        height,
        colour: rgba
            .chunks_exact(4)
            .map(|p| [p[0], p[1], p[2], p[3]].map(f32::from))
            .collect(),
        weight: received
            .iter()
            .map(|&r| if r { 1.0 } else { 0.0 })
            .collect(),
    };
    let mut pyramid = vec![finest];
    while pyramid.last().is_some_and(|l| l.width > 1 || l.height > 1) {
        let coarser = pyramid.last().expect("not empty").pull();
        pyramid.push(coarser);
    }
    for j in (0..pyramid.len() - 1).rev() {
        let (fine, coarse) = pyramid.split_at_mut(j + 1);
        fine[j].push(&coarse[0]);
    }
    let mut out = rgba.to_vec();
    for ((o, colour), &got) in out
        .chunks_exact_mut(4)
        .zip(&pyramid[0].colour)
        .zip(received)
    {
        if !got {
            for (byte, c) in o.iter_mut().zip(colour) {
                *byte = c.round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    out
}

/// Peak signal-to-noise ratio of the RGB channels of two RGBA8 images, in dB
/// (infinite for identical images).
pub fn psnr(a: &[u8], b: &[u8]) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for (p, q) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        for c in 0..3 {
            let d = p[c] as f64 - q[c] as f64;
            sum += d * d;
            count += 1;
        }
    }
    let mse = sum / count.max(1) as f64;
    10.0 * (255.0f64 * 255.0 / mse).log10()
}

#[cfg(test)]
mod tests;
