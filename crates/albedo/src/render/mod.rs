//! Pictures: PNG plots drawn with plotters and an embedded font (DejaVu
//! Sans, Bitstream Vera licence in `assets/`), so no system fonts are needed.

pub mod plots;

pub mod image;

/// The demo's report page (HTML).
pub mod report;

/// `albedo view`: an interactive WebGL page (three.js).
pub mod viewer;
