// A 5x7 bitmap font (our own glyphs) and a rasterizer that turns lines of text
// into an 8-bit coverage mask, for the viewer's overlay. Lower-case letters are
// drawn as capitals; characters without a glyph as '?'.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace lf::view {

inline constexpr int kGlyphWidth = 5;
inline constexpr int kGlyphHeight = 7;
inline constexpr int kGlyphAdvance = 6;   // columns per character, incl. spacing
inline constexpr int kLineAdvance = 9;    // rows per line, incl. spacing

// Row bits of a glyph: rows[r] bit (4 - c) is column c of row r, top row first.
// Returns the '?' glyph for characters the font lacks.
const uint8_t* GlyphRows(char c);
bool HasGlyph(char c);

struct TextMask {
  int width = 0, height = 0;
  std::vector<uint8_t> alpha;  // width * height, row-major, top first; 255 = ink
};

// The mask of `lines`, each pixel of the font scaled to scale x scale, with a
// `pad`-pixel margin. Empty input gives an empty mask.
TextMask RasterizeText(const std::vector<std::string>& lines, int scale = 2, int pad = 4);

}  // namespace lf::view
