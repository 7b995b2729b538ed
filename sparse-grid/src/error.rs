use thiserror::Error;

/// Why a grid could not be built.
#[derive(Debug, Error, PartialEq)]
pub enum GridError {
    #[error("sparse-grid level {level} is out of range: supported levels are 1 to {max}")]
    LevelOutOfRange { level: u32, max: u32 },
    #[error("the function value at grid point x = {x:?} (level {level:?}, index {index:?}) is {value}, not a finite number")]
    NonFiniteValue {
        x: [f64; 3],
        level: [u8; 3],
        index: [u32; 3],
        value: f64,
    },
    #[error("expected {expected} values (one per grid point), got {got}")]
    WrongValueCount { expected: usize, got: usize },
}
