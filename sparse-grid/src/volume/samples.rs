//! A volume's voxels in their own sample type: a u8 volume of `n` voxels
//! takes `n` bytes, not `8 n` as f64 would. The file's bytes are read
//! straight into the typed vector (one allocation of exactly the data's
//! length), swapped in place where the file's byte order is not the
//! machine's, and converted to f64 one value at a time where they are used.

use super::{SampleType, VolumeError};
use std::io::Read;

/// The voxels, x fastest, in their sample type.
#[derive(Clone, Debug)]
pub(super) enum Samples {
    U8(Vec<u8>),
    I8(Vec<i8>),
    U16(Vec<u16>),
    I16(Vec<i16>),
    U32(Vec<u32>),
    I32(Vec<i32>),
    F32(Vec<f32>),
    F64(Vec<f64>),
}

/// One stored sample: plain old data, any bit pattern valid, read as f64.
pub(super) trait Sample: bytemuck::Pod {
    fn to_f64(self) -> f64;
    fn swap_bytes(self) -> Self;
}

macro_rules! integer_sample {
    ($($t:ty),*) => {$(
        impl Sample for $t {
            fn to_f64(self) -> f64 {
                self as f64
            }
            fn swap_bytes(self) -> Self {
                <$t>::swap_bytes(self)
            }
        }
    )*};
}
integer_sample!(u8, i8, u16, i16, u32, i32);

impl Sample for f32 {
    fn to_f64(self) -> f64 {
        self as f64
    }
    fn swap_bytes(self) -> Self {
        f32::from_bits(self.to_bits().swap_bytes())
    }
}

impl Sample for f64 {
    fn to_f64(self) -> f64 {
        self
    }
    fn swap_bytes(self) -> Self {
        f64::from_bits(self.to_bits().swap_bytes())
    }
}

/// A sample converted from f64 (saturating, rounding; checked by the
/// caller).
pub(super) trait FromF64 {
    fn from_f64(v: f64) -> Self;
}

macro_rules! from_f64 {
    ($($t:ty),*) => {$(
        impl FromF64 for $t {
            fn from_f64(v: f64) -> Self {
                v as $t
            }
        }
    )*};
}
from_f64!(u8, i8, u16, i16, u32, i32, f32, f64);

/// Calls `$body` with `$v` bound to the typed vector, whatever the type.
macro_rules! each {
    ($samples:expr, $v:ident => $body:expr) => {
        match $samples {
            Samples::U8($v) => $body,
            Samples::I8($v) => $body,
            Samples::U16($v) => $body,
            Samples::I16($v) => $body,
            Samples::U32($v) => $body,
            Samples::I32($v) => $body,
            Samples::F32($v) => $body,
            Samples::F64($v) => $body,
        }
    };
}
pub(super) use each;

impl Samples {
    pub fn len(&self) -> usize {
        each!(self, v => v.len())
    }

    pub fn get(&self, index: usize) -> f64 {
        each!(self, v => v[index].to_f64())
    }

    pub fn sample_type(&self) -> SampleType {
        match self {
            Samples::U8(_) => SampleType::U8,
            Samples::I8(_) => SampleType::I8,
            Samples::U16(_) => SampleType::U16,
            Samples::I16(_) => SampleType::I16,
            Samples::U32(_) => SampleType::U32,
            Samples::I32(_) => SampleType::I32,
            Samples::F32(_) => SampleType::F32,
            Samples::F64(_) => SampleType::F64,
        }
    }

    /// `values` stored as `kind`, if each one is exactly a value of it.
    pub fn of_f64(kind: SampleType, values: &[f64]) -> Option<Samples> {
        fn typed<T: Sample + FromF64>(values: &[f64]) -> Option<Vec<T>> {
            values
                .iter()
                .map(|&v| Some(T::from_f64(v)).filter(|t| t.to_f64() == v))
                .collect()
        }
        Some(match kind {
            SampleType::U8 => Samples::U8(typed(values)?),
            SampleType::I8 => Samples::I8(typed(values)?),
            SampleType::U16 => Samples::U16(typed(values)?),
            SampleType::I16 => Samples::I16(typed(values)?),
            SampleType::U32 => Samples::U32(typed(values)?),
            SampleType::I32 => Samples::I32(typed(values)?),
            SampleType::F32 => Samples::F32(typed(values)?),
            SampleType::F64 => Samples::F64(values.to_vec()),
        })
    }

    /// `count` zero samples of `kind`, allocated at once (the pages are
    /// the system's zeroed ones until written).
    fn zeros(kind: SampleType, count: usize) -> Samples {
        match kind {
            SampleType::U8 => Samples::U8(vec![0; count]),
            SampleType::I8 => Samples::I8(vec![0; count]),
            SampleType::U16 => Samples::U16(vec![0; count]),
            SampleType::I16 => Samples::I16(vec![0; count]),
            SampleType::U32 => Samples::U32(vec![0; count]),
            SampleType::I32 => Samples::I32(vec![0; count]),
            SampleType::F32 => Samples::F32(vec![0.0; count]),
            SampleType::F64 => Samples::F64(vec![0.0; count]),
        }
    }

    fn bytes_mut(&mut self) -> &mut [u8] {
        each!(self, v => bytemuck::cast_slice_mut(v.as_mut_slice()))
    }

    /// Exactly `count` samples of `kind` from `reader`, in the file's byte
    /// order, refusing non-finite floats by their index. `more` says
    /// whether the reader holds anything past them, for the caller to
    /// refuse.
    pub fn read(
        path: &str,
        reader: &mut impl Read,
        kind: SampleType,
        count: usize,
        big_endian: bool,
    ) -> Result<Samples, ReadProblem> {
        let mut samples = Samples::zeros(kind, count);
        let bytes = samples.bytes_mut();
        let mut filled = 0;
        while filled < bytes.len() {
            match reader.read(&mut bytes[filled..]) {
                Ok(0) => return Err(ReadProblem::Short { filled }),
                Ok(n) => filled += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(ReadProblem::Io { filled, source: e }),
            }
        }
        let mut one = [0u8; 1];
        loop {
            match reader.read(&mut one) {
                Ok(0) => break,
                Ok(_) => return Err(ReadProblem::Long),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(ReadProblem::Io { filled, source: e }),
            }
        }
        if big_endian != cfg!(target_endian = "big") {
            each!(&mut samples, v => v.iter_mut().for_each(|s| *s = s.swap_bytes()));
        }
        let float = matches!(kind, SampleType::F32 | SampleType::F64);
        let non_finite = || (0..samples.len()).find(|&i| !samples.get(i).is_finite());
        if let Some(index) = float.then(non_finite).flatten() {
            return Err(ReadProblem::Invalid(VolumeError::NonFinite {
                path: path.into(),
                index,
                value: samples.get(index),
            }));
        }
        Ok(samples)
    }
}

/// Two volumes are the same when they hold the same values, whatever the
/// types they are stored in.
impl PartialEq for Samples {
    fn eq(&self, other: &Self) -> bool {
        self.len() == other.len() && (0..self.len()).all(|i| self.get(i) == other.get(i))
    }
}

/// Why [`Samples::read`] stopped, for the caller to name with its source.
pub(super) enum ReadProblem {
    /// The data ended after `filled` bytes.
    Short {
        filled: usize,
    },
    /// There is more data than the voxels take.
    Long,
    Io {
        filled: usize,
        source: std::io::Error,
    },
    Invalid(VolumeError),
}

/// The trilinear interpolant of `values` (`dims`, x fastest, voxel `i` at
/// `(i + 1/2) / n`) at `x` in the unit cube, constant beyond the outermost
/// centres.
pub(super) fn trilinear<T: Sample>(values: &[T], dims: [usize; 3], x: [f64; 3]) -> f64 {
    let mut base = [0usize; 3];
    let mut weight = [0.0f64; 3];
    for j in 0..3 {
        let n = dims[j];
        let t = (x[j] * n as f64 - 0.5).clamp(0.0, (n - 1) as f64);
        base[j] = (t.floor() as usize).min(n.saturating_sub(2));
        weight[j] = if n == 1 { 0.0 } else { t - base[j] as f64 };
    }
    let at = |i: usize, j: usize, k: usize| {
        let (i, j, k) = (
            (base[0] + i).min(dims[0] - 1),
            (base[1] + j).min(dims[1] - 1),
            (base[2] + k).min(dims[2] - 1),
        );
        values[i + dims[0] * (j + dims[1] * k)].to_f64()
    };
    let mut value = 0.0;
    for (k, wk) in [(0, 1.0 - weight[2]), (1, weight[2])] {
        for (j, wj) in [(0, 1.0 - weight[1]), (1, weight[1])] {
            for (i, wi) in [(0, 1.0 - weight[0]), (1, weight[0])] {
                value += wi * wj * wk * at(i, j, k);
            }
        }
    }
    value
}
