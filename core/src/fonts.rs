//! The TrueType font the plots and renderings draw their text with (plotters needs one
//! registered; setup installs fonts-dejavu-core).

/// Where the font is looked for, in order.
pub const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
];

/// The first font of [`FONT_PATHS`] that can be read, for the life of the process; the error
/// says where it looked.
pub fn system_font() -> Result<&'static [u8], String> {
    for p in FONT_PATHS {
        if let Ok(bytes) = std::fs::read(p) {
            return Ok(Box::leak(bytes.into_boxed_slice()));
        }
    }
    Err(format!("no TrueType font found (looked in {FONT_PATHS:?}); install fonts-dejavu-core"))
}
