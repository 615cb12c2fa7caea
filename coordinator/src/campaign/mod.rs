//! A campaign: many evolution runs planned from one file ([`plan`]) and kept in one directory
//! ([`campaign_dir`]), served by one coordinator whose workers take jobs of any of them
//! ([`board`]), and, once all have ended, the [`reevaluation`] of their best sets.

pub mod board;
pub mod campaign_dir;
pub mod plan;
pub mod reevaluation;
