//! The font plotters measures and rasterises text with under the `png` feature.
//!
//! plotters' `ab_glyph` font source only knows fonts registered at run time; the SVG figures
//! measure their text with it too once the feature is on, so every drawing entry point calls
//! [`ensure_registered`] first. The font is bundled (assets/, licence beside it), so no
//! system font library (fontconfig) is needed.

/// Registers DejaVu Sans as plotters' "sans-serif" (once per process); a no-op without `png`.
pub(crate) fn ensure_registered() {
    #[cfg(feature = "png")]
    {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            let bytes: &'static [u8] = include_bytes!("../assets/DejaVuSans.ttf");
            // The bytes are a fixed, valid TrueType file: a failure is a build defect.
            if plotters::style::register_font(
                "sans-serif",
                plotters::style::FontStyle::Normal,
                bytes,
            )
            .is_err()
            {
                panic!("the bundled assets/DejaVuSans.ttf is not a valid font");
            }
        });
    }
}
