//! The elements a self-contained report section is built from (the Sobol and subset
//! sections): [`Piece`], a part of the one document model of [`super::doc`], which maps
//! them onto its blocks ([`super::doc::push_pieces`]).

pub use super::doc::Piece;
