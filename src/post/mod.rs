//! Post-processing of what runs wrote: `analyze` (peaks, RMS, harmonics against the record), `plot`,
//! `audit` (conservation and energy balance), `identify` (the structure model from an empty-tank record),
//! the dam-break front and the validation reports.
pub mod analysis;
pub mod audit;
pub mod identification;
pub mod plot;
pub mod report;
pub mod surge;
