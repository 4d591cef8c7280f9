//! What every figure the crate writes shares: the bundled font, SVG and PNG written together
//! and moved into place only once both are drawn, and the error of a failed drawing call.

use crate::error::{Error, Result};
use crate::experiment::files;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

/// A chart with both axes in f64, as every figure here draws.
pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Registers the bundled font as "sans-serif" (once per process).
pub(crate) fn font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // DejaVu Sans (Bitstream Vera licence, data/fonts/LICENSE-DejaVu.txt): text rendering
        // must not depend on the machine's fonts.
        let bytes: &'static [u8] = include_bytes!("../../data/fonts/DejaVuSans.ttf");
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .unwrap_or_else(|_| panic!("the bundled font parses"));
    });
}

/// Draws `name`.svg and `name`.png through `draw(svg, png)` onto staging files beside them,
/// then moves both into place ([`files::commit`]): a reader never sees a half-drawn figure.
/// A file error names `field` (the option or folder the user chose) and the path.
pub(crate) fn both_formats(
    name: &Path,
    field: &'static str,
    draw: impl FnOnce(&Path, &Path) -> Result<()>,
) -> Result<()> {
    let (svg, png) = (name.with_extension("svg"), name.with_extension("png"));
    let (svg_tmp, png_tmp) = (files::staging_path(&svg), files::staging_path(&png));
    let drawn = draw(&svg_tmp, &png_tmp);
    let committed = drawn.and_then(|()| {
        for (tmp, path) in [(&svg_tmp, &svg), (&png_tmp, &png)] {
            files::commit(tmp, path).map_err(|e| Error::config(field, format!("{}: {e}", path.display())))?;
        }
        Ok(())
    });
    if committed.is_err() {
        std::fs::remove_file(&svg_tmp).ok();
        std::fs::remove_file(&png_tmp).ok();
    }
    committed
}

/// The error of a failed drawing call in figure `what`.
pub(crate) fn plot_err<E: std::fmt::Display>(what: &'static str) -> impl Fn(E) -> Error {
    move |e| Error::config(what, e.to_string())
}
