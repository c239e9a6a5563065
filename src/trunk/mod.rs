//! The trunk extraction pipeline of paper 003 (Song, Sun & Iagnemma), DESIGN.md §2.
pub mod circle;
pub mod section;
pub mod segment;
