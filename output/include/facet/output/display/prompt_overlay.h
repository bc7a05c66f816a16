#pragma once
// The prompt overlay of the avatar display: text and a progress bar drawn over the avatar, for
// facetd's guided calibration (issue 34; firmware/facetd/calibrate_screen.h fills it). Three parts:
//  - GlyphAtlas: printable ASCII rasterised ONCE by FreeType (Debian's libfreetype6) from a TTF
//    found at run time (find_font: Debian's fonts-dejavu-core by default) into one 8-bit coverage
//    texture, at one or more pixel sizes;
//  - layout_prompt: where the panel, the lines of text and the bar go (pure, for tests);
//  - OverlayRenderer: draws a layout with GLES 2 (GLSL ES 1.00): one texture, one vertex buffer
//    made at create(), one draw call; nothing is allocated per frame.
// Text is drawn at scale 1 on whole pixels with nearest sampling, so a glyph's pixels are the
// atlas's texels, i.e. FreeType's own coverage, blended over the panel (tests/output/display
// test_prompt_overlay.cpp compares them).

#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "facet/hal/error.h"
#include "facet/tracker/track_result.h"

namespace facet::output::display {

// `configured` when not empty (ENOENT naming it when absent), else the first that exists of
// DejaVu Sans Bold and DejaVu Sans in /usr/share/fonts/truetype/dejavu (Debian's fonts-dejavu-core,
// on the host and in the arm64 board's root), ENOENT listing them when none does.
Result<std::string> find_font(const std::string& configured);

// Characters 32..126; any other byte is drawn as '?'.
inline constexpr int kFirstGlyph = 32, kNumGlyphs = 95;

struct Glyph {
  int x = 0, y = 0, w = 0, h = 0;  // the bitmap's texels in the atlas
  int left = 0, top = 0;           // bitmap origin from the pen: left to the right, top above the baseline
  int advance = 0;                 // pen advance, pixels
};

// One pixel size of the font.
struct GlyphSet {
  int pixel_px = 0;                        // the em height asked of FreeType
  int ascender = 0, descender = 0;         // pixels above / below (≤ 0) the baseline
  int line_height = 0;                     // baseline to baseline
  std::array<Glyph, kNumGlyphs> glyphs{};
  const Glyph& glyph(char c) const;
  int text_width(std::string_view text) const;  // sum of the advances, pixels
};

struct GlyphAtlas {
  int width = 0, height = 0;      // texels
  std::vector<uint8_t> coverage;  // width × height, row 0 first; 0 = empty, 255 = covered
  std::vector<GlyphSet> sets;     // one per size asked for, in that order
  // A kSolid × kSolid block of 255 at the atlas's origin: what the panel and bar sample.
  static constexpr int kSolid = 4;
};

// Rasterises the glyphs at each of `pixel_px` (1..128) with FreeType's normal (8-bit antialiased)
// render mode and packs them in rows into an atlas at most 2048 wide and high (a GLES 2 minimum
// on VC4). Errors name the font file or the size.
Result<GlyphAtlas> build_glyph_atlas(const std::string& font_path, std::span<const int> pixel_px);

// What the overlay shows. Plain arrays: filling it allocates nothing (set_text truncates).
struct PromptOverlay {
  enum class Tone : uint8_t { kNormal, kGood, kBad };
  std::array<char, 96> heading{};       // small, first line ("Calibration  3 / 17")
  std::array<char, 160> instruction{};  // large, wrapped over up to 3 lines ("Smile broadly")
  std::array<char, 160> detail{};       // small, under it ("accepted 2 of 3", an end's reason)
  float progress = -1;                  // the bar's filled share, 0..1; < 0: no bar
  Tone tone = Tone::kNormal;            // the bar's and the detail's colour: blue, green, red
  // The avatar shows the pose and expression asked for instead of the tracked face (the display
  // sink draws it as the user's mirror image: DESIGN §2 mirror of these).
  bool show_target = false;
  float target_yaw_deg = 0, target_pitch_deg = 0, target_roll_deg = 0;  // DESIGN §2
  std::array<float, tracker::kNumBlendshapes> target_weights{};          // ARKit order
};

template <size_t N>
void set_text(std::array<char, N>& dst, std::string_view s) {
  const size_t n = std::min(s.size(), N - 1);
  std::copy_n(s.data(), n, dst.data());
  dst[n] = '\0';
}

// Where things go on a width × height target (pixels, y down, origin top-left). The panel is a
// band along the bottom, left of the picture-in-picture (`pip_fraction` of the width, as
// RendererOptions); sets[0] of the atlas is the large text, sets[1] (or sets[0]) the small.
struct PromptLayout {
  struct Rect {
    int x = 0, y = 0, w = 0, h = 0;
  };
  struct Line {
    int x = 0, baseline = 0;  // pen start
    int set = 0;              // index into GlyphAtlas::sets
    std::string_view text;    // into the PromptOverlay
    PromptOverlay::Tone tone = PromptOverlay::Tone::kNormal;
    bool dim = false;         // the heading: grey
  };
  Rect panel, bar_back, bar_fill;  // bar_* empty (w = 0) without a bar
  std::array<Line, 6> lines{};
  int num_lines = 0;
};
// The glyph sizes to build for a target of `height` pixels: large, small.
std::array<int, 2> prompt_text_sizes(int height);
void layout_prompt(const PromptOverlay& overlay, const GlyphAtlas& atlas, int width, int height,
                   float pip_fraction, PromptLayout& out);

// Draws layouts over whatever is in the bound framebuffer (blending on, depth test off).
// Ownership: owns its GL objects and a copy of the atlas's metrics. Requires the context current
// for create(), draw() and destruction. Thread safety: one thread. Real time: draw() allocates
// nothing (a layout's quads beyond kMaxQuads are not drawn).
class OverlayRenderer {
 public:
  static constexpr int kMaxQuads = 640;
  static Result<std::unique_ptr<OverlayRenderer>> create(GlyphAtlas atlas, float pip_fraction);
  ~OverlayRenderer();
  Result<void> draw(const PromptOverlay& overlay, int width, int height);
  const GlyphAtlas& atlas() const;
  const PromptLayout& last_layout() const;

  struct Impl;

 private:
  explicit OverlayRenderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Implemented by the display sink (create_sink("display", ...)): how facetd's calibration puts its
// prompts on the screen the config names. Called on the thread that calls the sink's publish().
class PromptOverlayTarget {
 public:
  // Before open(): open() then also finds the font (the sink's `font` option, find_font) and builds
  // the atlas and overlay renderer; their errors fail open().
  virtual void enable_prompt_overlay() = 0;
  // Drawn over each later publish() until changed; nullptr: none. Borrowed: it must stay valid
  // and unchanged during publish().
  virtual void set_prompt_overlay(const PromptOverlay* overlay) = 0;

 protected:
  ~PromptOverlayTarget() = default;
};

}  // namespace facet::output::display
