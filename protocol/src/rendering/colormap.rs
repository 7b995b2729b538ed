//! The colour maps of X-ray and MIP: a pixel shows `colormap(grey(v))`,
//! where `grey(v) = 1 - exp(-k v)` is the grey level in [0, 1]. The maps
//! are tables (data, in [`tables`]), read by the render ranks for the
//! pixels and by the viewer for its legend, so the window and an offline
//! `render-node render` show the same colours.
//!
//! Where the tables come from:
//! - `grey`: black to white, two entries, so that the map is the identity
//!   to the last bit (grey frames are what they were before colour maps).
//! - `viridis` and `inferno`: the 256-entry tables of matplotlib
//!   (`lib/matplotlib/_cm_listed.py`, `_viridis_data` and `_inferno_data`,
//!   by Nathaniel J. Smith, Stefan van der Walt and Eric Firing, CC0).
//! - `cool_to_warm`: Kenneth Moreland's diverging map ("Diverging Color
//!   Maps for Scientific Visualization", 2009; ParaView's "Cool to Warm"),
//!   the 33 entries of his `CoolWarmFloat33.csv` as matplotlib carries them
//!   (`lib/matplotlib/_cm.py`, `_coolwarm_data`).
//!
//! Between entries the colour is interpolated linearly in RGB.

mod tables;

/// A colour map, named in scene files and on the wire by [`Colormap::name`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Colormap {
    #[default]
    Grey,
    Viridis,
    Inferno,
    CoolToWarm,
}

const GREY: [[f64; 3]; 2] = [[0.0; 3], [1.0; 3]];

impl Colormap {
    pub const ALL: [Colormap; 4] = [
        Colormap::Grey,
        Colormap::Viridis,
        Colormap::Inferno,
        Colormap::CoolToWarm,
    ];

    /// The name in scene files, on the wire and on command lines.
    pub fn name(self) -> &'static str {
        match self {
            Colormap::Grey => "grey",
            Colormap::Viridis => "viridis",
            Colormap::Inferno => "inferno",
            Colormap::CoolToWarm => "cool_to_warm",
        }
    }

    /// The table: equally spaced colours from grey level 0 to 1.
    pub fn table(self) -> &'static [[f64; 3]] {
        match self {
            Colormap::Grey => &GREY,
            Colormap::Viridis => &tables::VIRIDIS,
            Colormap::Inferno => &tables::INFERNO,
            Colormap::CoolToWarm => &tables::COOL_TO_WARM,
        }
    }

    /// The colour of grey level `g` (clamped to [0, 1]; NaN is 0).
    pub fn at(self, g: f64) -> [f64; 3] {
        let table = self.table();
        let g = if g.is_nan() { 0.0 } else { g.clamp(0.0, 1.0) };
        let along = g * (table.len() - 1) as f64;
        let i = (along.floor() as usize).min(table.len() - 2);
        let t = along - i as f64;
        let (a, b) = (table[i], table[i + 1]);
        // Weighted, so that both ends are the entries to the last bit.
        std::array::from_fn(|c| a[c] * (1.0 - t) + b[c] * t)
    }

    /// The steepest slope of any channel over the grey level: a grey error
    /// of `e` moves a displayed channel by at most `e` times this (1 for
    /// grey), which the display tolerance must account for.
    pub fn steepest_slope(self) -> f64 {
        let table = self.table();
        let steps = (table.len() - 1) as f64;
        table
            .windows(2)
            .flat_map(|pair| (0..3).map(move |c| (pair[1][c] - pair[0][c]).abs()))
            .fold(0.0, f64::max)
            * steps
    }
}

impl std::fmt::Display for Colormap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Colormap {
    type Err = String;

    /// A name of [`Colormap::ALL`] (and `gray` for `grey`); an unknown one
    /// is refused by name, listing the known ones.
    fn from_str(name: &str) -> Result<Self, String> {
        if name == "gray" {
            return Ok(Colormap::Grey);
        }
        Colormap::ALL
            .into_iter()
            .find(|map| map.name() == name)
            .ok_or_else(|| {
                let known: Vec<&str> = Colormap::ALL.iter().map(|m| m.name()).collect();
                // A client's name is quoted, cut to 160 bytes: a refusal
                // stays small whatever it was sent.
                let quoted = crate::frame::truncated(name, 160);
                format!(
                    "unknown colormap {quoted:?}: the colour maps are {}",
                    known.join(", ")
                )
            })
    }
}

impl serde::Serialize for Colormap {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

/// By name, through [`std::str::FromStr`], so that a scene file or a
/// client with an unknown name hears which names there are.
impl<'de> serde::Deserialize<'de> for Colormap {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let name = std::borrow::Cow::<'de, str>::deserialize(deserializer)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests;
