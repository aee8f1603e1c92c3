//! Criterion benches of sitetwin's inner loops live in `benches/`; run them with
//! `cargo bench -p sitetwin-bench`. Whole-pipeline figures come from `sitetwin bench …`.
