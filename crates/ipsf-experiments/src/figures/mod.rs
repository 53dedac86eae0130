//! One module per figure. Each function writes its CSV first, then plots
//! drawn from that CSV and image sheets, and returns its report section.

use ipsf_core::Result;

use crate::ctx::Ctx;
use crate::report::Section;

pub mod fig10;
pub mod fig11;
pub mod fig2;
pub mod fig34;
pub mod fig56;
pub mod fig78;
pub mod noise;

/// A figure: its name (for progress messages) and its function.
pub type Figure = (&'static str, fn(&Ctx) -> Result<Section>);

/// Every figure, in report order.
pub const ALL: &[Figure] = &[
    ("Fig. 2: IPSF change and anisotropy", fig2::run),
    ("Figs. 3-4: x-t slices", fig34::run),
    ("Figs. 5-6: six motions", fig56::run),
    ("Figs. 7-8: quality against mu", fig78::run),
    ("Fig. 10: tilted target", fig10::run),
    ("Fig. 11: perspective lens", fig11::run),
    ("Quality against noise", noise::run),
];
