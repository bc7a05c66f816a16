// The prompt overlay (prompt_overlay.h): FreeType glyph atlas, layout, GLES 2 drawing.
#include "facet/output/display/prompt_overlay.h"

#include <ft2build.h>
#include FT_FREETYPE_H
#include <GLES2/gl2.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "gl_program.h"

namespace facet::output::display {

namespace {

constexpr const char* kDefaultFonts[] = {"/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf",
                                         "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"};

constexpr const char* kOverlayVertex = R"(
attribute vec2 a_pos;     // pixels, y down
attribute vec2 a_uv;      // atlas texels
attribute vec4 a_colour;
uniform vec2 u_inv_size;  // 1 / target size
uniform vec2 u_inv_atlas; // 1 / atlas size
varying vec2 v_uv;
varying vec4 v_colour;
void main() {
  vec2 ndc = a_pos * u_inv_size * 2.0 - 1.0;
  gl_Position = vec4(ndc.x, -ndc.y, 0.0, 1.0);
  v_uv = a_uv * u_inv_atlas;
  v_colour = a_colour;
}
)";
constexpr const char* kOverlayFragment = R"(
precision mediump float;
uniform sampler2D u_atlas;
varying vec2 v_uv;
varying vec4 v_colour;
void main() { gl_FragColor = vec4(v_colour.rgb, v_colour.a * texture2D(u_atlas, v_uv).a); }
)";

struct FtLibrary {
  FT_Library lib = nullptr;
  FT_Face face = nullptr;
  ~FtLibrary() {
    if (face) FT_Done_Face(face);
    if (lib) FT_Done_FreeType(lib);
  }
};

std::string ft_error(FT_Error e) {
  const char* s = FT_Error_String(e);  // NULL unless FreeType was built with error strings
  return s ? s : "FreeType error " + std::to_string(e);
}

// RGBA8 colours (straight alpha).
struct Rgba {
  uint8_t r, g, b, a;
};
constexpr Rgba kPanel{12, 14, 20, 190}, kText{255, 255, 255, 255}, kDim{170, 176, 190, 255},
    kBarBack{60, 64, 76, 255};
Rgba tone_colour(PromptOverlay::Tone t) {
  switch (t) {
    case PromptOverlay::Tone::kGood: return {90, 220, 110, 255};
    case PromptOverlay::Tone::kBad: return {255, 96, 80, 255};
    case PromptOverlay::Tone::kNormal: break;
  }
  return {90, 170, 255, 255};
}

}  // namespace

Result<std::string> find_font(const std::string& configured) {
  std::error_code ec;
  if (!configured.empty()) {
    if (std::filesystem::is_regular_file(configured, ec)) return configured;
    return fail(ENOENT, "font '" + configured + "' does not exist");
  }
  for (const char* f : kDefaultFonts)
    if (std::filesystem::is_regular_file(f, ec)) return std::string(f);
  return fail(ENOENT, std::string("no font: neither ") + kDefaultFonts[0] + " nor " + kDefaultFonts[1] +
                          " exists (Debian's fonts-dejavu-core)");
}

const Glyph& GlyphSet::glyph(char c) const {
  const int i = int(static_cast<unsigned char>(c)) - kFirstGlyph;
  return glyphs[size_t(i >= 0 && i < kNumGlyphs ? i : '?' - kFirstGlyph)];
}

int GlyphSet::text_width(std::string_view text) const {
  int w = 0;
  for (char c : text) w += glyph(c).advance;
  return w;
}

Result<GlyphAtlas> build_glyph_atlas(const std::string& font_path, std::span<const int> pixel_px) {
  FtLibrary ft;
  if (FT_Error e = FT_Init_FreeType(&ft.lib)) return fail(EIO, "FreeType: " + ft_error(e));
  if (FT_Error e = FT_New_Face(ft.lib, font_path.c_str(), 0, &ft.face))
    return fail(EINVAL, "font '" + font_path + "': " + ft_error(e));
  // Rasterise every glyph of every size first (FreeType reuses its slot), then pack.
  struct Bitmap {
    int set, index, w, h;
    std::vector<uint8_t> pixels;
  };
  std::vector<Bitmap> bitmaps;
  GlyphAtlas atlas;
  for (size_t s = 0; s < pixel_px.size(); ++s) {
    const int px = pixel_px[s];
    if (px < 1 || px > 128) return fail(EINVAL, "glyph size " + std::to_string(px) + " px is outside 1..128");
    if (FT_Error e = FT_Set_Pixel_Sizes(ft.face, 0, FT_UInt(px)))
      return fail(EINVAL, "font '" + font_path + "' at " + std::to_string(px) + " px: " + ft_error(e));
    GlyphSet set;
    set.pixel_px = px;
    const FT_Size_Metrics& m = ft.face->size->metrics;
    set.ascender = int(m.ascender >> 6), set.descender = int(m.descender >> 6), set.line_height = int(m.height >> 6);
    for (int i = 0; i < kNumGlyphs; ++i) {
      if (FT_Error e = FT_Load_Char(ft.face, FT_ULong(kFirstGlyph + i), FT_LOAD_RENDER))
        return fail(EINVAL, "font '" + font_path + "': glyph " + std::to_string(kFirstGlyph + i) + ": " + ft_error(e));
      const FT_GlyphSlot g = ft.face->glyph;
      Glyph& out = set.glyphs[size_t(i)];
      out.left = g->bitmap_left, out.top = g->bitmap_top, out.advance = int(g->advance.x >> 6);
      out.w = int(g->bitmap.width), out.h = int(g->bitmap.rows);
      if (g->bitmap.pixel_mode != FT_PIXEL_MODE_GRAY && out.w > 0)
        return fail(EINVAL, "font '" + font_path + "': not an 8-bit grey rendering");
      Bitmap b{int(s), i, out.w, out.h, std::vector<uint8_t>(size_t(out.w) * size_t(out.h))};
      for (int y = 0; y < out.h; ++y)
        std::copy_n(g->bitmap.buffer + ptrdiff_t(y) * g->bitmap.pitch, out.w, b.pixels.data() + size_t(y) * size_t(out.w));
      bitmaps.push_back(std::move(b));
    }
    atlas.sets.push_back(set);
  }
  // Shelf packing, tallest first, one texel of gap (nearest sampling never bleeds, but keep it clean).
  std::vector<size_t> order(bitmaps.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return bitmaps[a].h > bitmaps[b].h; });
  int widest = GlyphAtlas::kSolid;
  for (const Bitmap& b : bitmaps) widest = std::max(widest, b.w + 1);
  atlas.width = std::min(2048, std::max(256, 1 << int(std::ceil(std::log2(std::max(widest * 12, 256))))));
  int x = GlyphAtlas::kSolid + 1, y = 0, shelf = GlyphAtlas::kSolid + 1;
  for (size_t k : order) {
    Bitmap& b = bitmaps[k];
    if (x + b.w + 1 > atlas.width) x = 0, y += shelf, shelf = 0;
    Glyph& g = atlas.sets[size_t(b.set)].glyphs[size_t(b.index)];
    g.x = x, g.y = y;
    x += b.w + 1, shelf = std::max(shelf, b.h + 1);
  }
  atlas.height = y + shelf;
  if (atlas.height > 2048) return fail(EINVAL, "glyph atlas of '" + font_path + "': the sizes need more than 2048 rows");
  atlas.coverage.assign(size_t(atlas.width) * size_t(atlas.height), 0);
  for (int r = 0; r < GlyphAtlas::kSolid; ++r)
    std::fill_n(atlas.coverage.begin() + ptrdiff_t(r) * atlas.width, GlyphAtlas::kSolid, uint8_t(255));
  for (const Bitmap& b : bitmaps) {
    const Glyph& g = atlas.sets[size_t(b.set)].glyphs[size_t(b.index)];
    for (int r = 0; r < b.h; ++r)
      std::copy_n(b.pixels.data() + size_t(r) * size_t(b.w), b.w,
                  atlas.coverage.begin() + ptrdiff_t(g.y + r) * atlas.width + g.x);
  }
  return atlas;
}

std::array<int, 2> prompt_text_sizes(int height) {
  return {std::clamp(int(std::lround(height / 22.0)), 8, 96), std::clamp(int(std::lround(height / 34.0)), 7, 64)};
}

void layout_prompt(const PromptOverlay& o, const GlyphAtlas& atlas, int width, int height, float pip_fraction,
                   PromptLayout& out) {
  out = PromptLayout{};
  if (atlas.sets.empty()) return;
  const int big = 0, small = atlas.sets.size() > 1 ? 1 : 0;
  const GlyphSet& L = atlas.sets[size_t(big)];
  const GlyphSet& S = atlas.sets[size_t(small)];
  const int margin = std::max(4, width / 80);  // as the renderer's PiP
  const int pip_w = std::max(16, int(float(width) * pip_fraction));
  const int pad = std::max(4, S.line_height / 2);
  out.panel.x = margin;
  out.panel.w = std::max(8 * L.pixel_px, width - pip_w - 3 * margin);
  const int text_w = out.panel.w - 2 * pad;
  int y = pad;  // relative to the panel's top, filled in below
  auto add = [&](int set, std::string_view text, int baseline, PromptOverlay::Tone tone, bool dim) {
    if (out.num_lines >= int(out.lines.size()) || text.empty()) return;
    out.lines[size_t(out.num_lines++)] = {pad, baseline, set, text, tone, dim};
  };
  const std::string_view heading(o.heading.data()), detail(o.detail.data());
  if (!heading.empty()) add(small, heading, y + S.ascender, PromptOverlay::Tone::kNormal, true), y += S.line_height;
  // Wrapped at spaces into up to `max_lines` lines (a word wider than the panel is cut by the width).
  auto wrapped = [&](int set, std::string_view rest, int max_lines, PromptOverlay::Tone tone) {
    const GlyphSet& g = atlas.sets[size_t(set)];
    for (int n = 0; n < max_lines && !rest.empty(); ++n) {
      size_t cut = rest.size();
      if (g.text_width(rest) > text_w) {
        cut = 0;
        for (size_t i = 0; i <= rest.size(); ++i)
          if ((i == rest.size() || rest[i] == ' ') && g.text_width(rest.substr(0, i)) <= text_w) cut = i;
        if (cut == 0)  // one long word: as many characters as fit
          while (cut < rest.size() && g.text_width(rest.substr(0, cut + 1)) <= text_w) ++cut;
        if (cut == 0) break;
      }
      add(set, rest.substr(0, cut), y + g.ascender, tone, false);
      y += g.line_height;
      rest.remove_prefix(std::min(rest.size(), cut));
      while (!rest.empty() && rest.front() == ' ') rest.remove_prefix(1);
    }
  };
  wrapped(big, std::string_view(o.instruction.data()), 3, PromptOverlay::Tone::kNormal);
  wrapped(small, detail, 2, o.tone);
  if (o.progress >= 0) {
    y += pad / 2;
    const int bar_h = std::max(3, S.pixel_px / 2);
    out.bar_back = {pad, y, text_w, bar_h};
    out.bar_fill = {pad, y, int(std::lround(double(text_w) * std::clamp(double(o.progress), 0.0, 1.0))), bar_h};
    y += bar_h;
  }
  out.panel.h = y + pad;
  out.panel.y = std::max(0, height - margin - out.panel.h);
  // To target coordinates.
  for (int i = 0; i < out.num_lines; ++i)
    out.lines[size_t(i)].x += out.panel.x, out.lines[size_t(i)].baseline += out.panel.y;
  for (PromptLayout::Rect* r : {&out.bar_back, &out.bar_fill}) r->x += out.panel.x, r->y += out.panel.y;
}

struct OverlayRenderer::Impl {
  struct Vertex {
    float x, y, u, v;
    Rgba c;
  };
  GlyphAtlas atlas;  // metrics; the coverage is dropped once uploaded
  float pip_fraction = 0.28f;
  Program prog;
  GLuint tex = 0, vbo = 0;
  GLint a_pos = -1, a_uv = -1, a_colour = -1, u_inv_size = -1, u_inv_atlas = -1, u_atlas = -1;
  std::vector<Vertex> verts;  // capacity kMaxQuads × 6, reserved at create()
  PromptLayout layout;

  ~Impl() {
    if (vbo) glDeleteBuffers(1, &vbo);
    if (tex) glDeleteTextures(1, &tex);
    if (prog.id) glDeleteProgram(prog.id);
  }

  void quad(float x0, float y0, float x1, float y1, float u0, float v0, float u1, float v1, Rgba c) {
    if (verts.size() + 6 > verts.capacity()) return;  // never reallocates
    const Vertex a{x0, y0, u0, v0, c}, b{x1, y0, u1, v0, c}, d{x0, y1, u0, v1, c}, e{x1, y1, u1, v1, c};
    for (const Vertex& v : {a, b, d, b, e, d}) verts.push_back(v);
  }
  void rect(const PromptLayout::Rect& r, Rgba c) {
    if (r.w <= 0 || r.h <= 0) return;
    const float s = GlyphAtlas::kSolid / 2.0f;  // a texel inside the solid block
    quad(float(r.x), float(r.y), float(r.x + r.w), float(r.y + r.h), s, s, s, s, c);
  }
  void text(const PromptLayout::Line& l, Rgba c) {
    const GlyphSet& set = atlas.sets[size_t(l.set)];
    int pen = l.x;
    for (char ch : l.text) {
      const Glyph& g = set.glyph(ch);
      if (g.w > 0 && g.h > 0) {
        const float x0 = float(pen + g.left), y0 = float(l.baseline - g.top);
        quad(x0, y0, x0 + float(g.w), y0 + float(g.h), float(g.x), float(g.y), float(g.x + g.w), float(g.y + g.h), c);
      }
      pen += g.advance;
    }
  }
};

OverlayRenderer::OverlayRenderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
OverlayRenderer::~OverlayRenderer() = default;
const GlyphAtlas& OverlayRenderer::atlas() const { return impl_->atlas; }
const PromptLayout& OverlayRenderer::last_layout() const { return impl_->layout; }

Result<std::unique_ptr<OverlayRenderer>> OverlayRenderer::create(GlyphAtlas atlas, float pip_fraction) {
  if (atlas.sets.empty() || atlas.width <= 0 || atlas.height <= 0) return fail(EINVAL, "overlay: an empty glyph atlas");
  auto m = std::make_unique<Impl>();
  auto p = link({kOverlayVertex}, kOverlayFragment, "overlay");
  if (!p) return unexpected(p.error());
  m->prog = *p;
  m->a_pos = m->prog.attr("a_pos"), m->a_uv = m->prog.attr("a_uv"), m->a_colour = m->prog.attr("a_colour");
  m->u_inv_size = m->prog.uni("u_inv_size"), m->u_inv_atlas = m->prog.uni("u_inv_atlas"), m->u_atlas = m->prog.uni("u_atlas");
  glGenTextures(1, &m->tex);
  glBindTexture(GL_TEXTURE_2D, m->tex);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);  // scale 1: texel = pixel
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_ALPHA, atlas.width, atlas.height, 0, GL_ALPHA, GL_UNSIGNED_BYTE,
               atlas.coverage.data());
  m->verts.reserve(size_t(kMaxQuads) * 6);
  glGenBuffers(1, &m->vbo);
  glBindBuffer(GL_ARRAY_BUFFER, m->vbo);
  glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(m->verts.capacity() * sizeof(Impl::Vertex)), nullptr, GL_DYNAMIC_DRAW);
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  if (GLenum e = glGetError(); e != GL_NO_ERROR) return fail(EIO, "overlay: GL error " + std::to_string(e) + " at create");
  atlas.coverage.clear();
  atlas.coverage.shrink_to_fit();
  m->atlas = std::move(atlas);
  m->pip_fraction = pip_fraction;
  return std::unique_ptr<OverlayRenderer>(new OverlayRenderer(std::move(m)));
}

Result<void> OverlayRenderer::draw(const PromptOverlay& o, int width, int height) {
  Impl& m = *impl_;
  layout_prompt(o, m.atlas, width, height, m.pip_fraction, m.layout);
  const PromptLayout& l = m.layout;
  m.verts.clear();
  m.rect(l.panel, kPanel);
  m.rect(l.bar_back, kBarBack);
  m.rect(l.bar_fill, tone_colour(o.tone));
  for (int i = 0; i < l.num_lines; ++i) {
    const PromptLayout::Line& line = l.lines[size_t(i)];
    m.text(line, line.dim ? kDim : line.tone != PromptOverlay::Tone::kNormal ? tone_colour(line.tone) : kText);
  }
  glViewport(0, 0, width, height);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_CULL_FACE);
  glEnable(GL_BLEND);
  glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  glUseProgram(m.prog.id);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, m.tex);
  glUniform1i(m.u_atlas, 0);
  glUniform2f(m.u_inv_size, 1.0f / float(width), 1.0f / float(height));
  glUniform2f(m.u_inv_atlas, 1.0f / float(m.atlas.width), 1.0f / float(m.atlas.height));
  glBindBuffer(GL_ARRAY_BUFFER, m.vbo);
  glBufferSubData(GL_ARRAY_BUFFER, 0, GLsizeiptr(m.verts.size() * sizeof(Impl::Vertex)), m.verts.data());
  const GLsizei stride = sizeof(Impl::Vertex);
  glVertexAttribPointer(GLuint(m.a_pos), 2, GL_FLOAT, GL_FALSE, stride, reinterpret_cast<const void*>(0));
  glVertexAttribPointer(GLuint(m.a_uv), 2, GL_FLOAT, GL_FALSE, stride, reinterpret_cast<const void*>(2 * sizeof(float)));
  glVertexAttribPointer(GLuint(m.a_colour), 4, GL_UNSIGNED_BYTE, GL_TRUE, stride,
                        reinterpret_cast<const void*>(4 * sizeof(float)));
  for (GLint a : {m.a_pos, m.a_uv, m.a_colour}) glEnableVertexAttribArray(GLuint(a));
  glDrawArrays(GL_TRIANGLES, 0, GLsizei(m.verts.size()));
  for (GLint a : {m.a_pos, m.a_uv, m.a_colour}) glDisableVertexAttribArray(GLuint(a));
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  glDisable(GL_BLEND);
  if (GLenum e = glGetError(); e != GL_NO_ERROR) return fail(EIO, "overlay: GL error " + std::to_string(e) + " in draw");
  return {};
}

}  // namespace facet::output::display
