//! What the benches share.

/// Deterministic quasi-random points in the unit cube (additive recurrence).
pub fn points(count: usize) -> Vec<[f64; 3]> {
    let alpha = [
        0.819_172_513_396_164_4,
        0.671_043_606_703_789_2,
        0.549_700_477_901_970_4,
    ];
    (1..=count)
        .map(|k| std::array::from_fn(|j| (k as f64 * alpha[j]).fract()))
        .collect()
}
