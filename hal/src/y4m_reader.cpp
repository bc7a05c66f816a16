#include "y4m_reader.h"

#include <charconv>
#include <string_view>

namespace facet::hal {

namespace {

// One line without its '\n'. false at end of stream before any byte; `too_long` when no '\n'
// came within kY4mMaxLine bytes.
bool read_line(std::istream& in, std::string& line, bool& too_long) {
  line.clear();
  too_long = false;
  for (;;) {
    int c = in.get();
    if (c == std::char_traits<char>::eof()) return !line.empty();
    if (c == '\n') return true;
    if (line.size() >= kY4mMaxLine) {
      too_long = true;
      return true;
    }
    line.push_back(char(c));
  }
}

// A whole decimal token, or nullopt-like false.
bool parse_int(std::string_view s, int64_t& out) {
  if (s.empty()) return false;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && p == s.data() + s.size();
}

}  // namespace

Result<Y4mReader> Y4mReader::open(std::istream& in, std::string name, uint64_t stream_bytes) {
  Y4mReader r;
  r.name_ = std::move(name);
  const std::string& nm = r.name_;
  std::string line;
  bool too_long = false;
  if (!read_line(in, line, too_long) || line.rfind("YUV4MPEG2", 0) != 0) {
    return fail(EBADMSG, "replay: '" + nm + "' is not a YUV4MPEG2 file (bad header)");
  }
  if (too_long) {
    return fail(EBADMSG, "replay: '" + nm + "': header longer than " + std::to_string(kY4mMaxLine) + " bytes");
  }
  std::string_view rest = std::string_view(line).substr(9);
  std::string chroma = "420";
  int64_t w = 0, h = 0;
  while (!rest.empty()) {
    size_t sp = rest.find(' ');
    std::string_view tok = rest.substr(0, sp);
    rest = sp == std::string_view::npos ? std::string_view() : rest.substr(sp + 1);
    if (tok.empty()) continue;
    std::string_view val = tok.substr(1);
    if (tok[0] == 'W' || tok[0] == 'H') {
      int64_t v = 0;
      const bool number = parse_int(val, v);
      if (number && v == 0) {
        return fail(EINVAL, "replay: '" + nm + "' declares a zero-size frame (W/H in the header)");
      }
      if (!number || v < 1 || v > kY4mMaxSide) {
        return fail(EINVAL, "replay: '" + nm + "': header field " + std::string(tok) +
                                ": expected an integer in [1, " + std::to_string(kY4mMaxSide) + "]");
      }
      (tok[0] == 'W' ? w : h) = v;
    } else if (tok[0] == 'C') {
      chroma = std::string(val);
    } else if (tok[0] == 'F') {
      size_t colon = val.find(':');
      int64_t num = 0, den = 0;
      if (colon != std::string_view::npos && parse_int(val.substr(0, colon), num) &&
          parse_int(val.substr(colon + 1), den) && num > 0 && den > 0) {
        r.header_.fps = double(num) / double(den);
      }
    }
  }
  if (w == 0 || h == 0) {
    return fail(EINVAL, "replay: '" + nm + "' declares a zero-size frame (W/H in the header)");
  }
  if (w * h > kY4mMaxPixels) {
    return fail(EINVAL, "replay: '" + nm + "': W" + std::to_string(w) + " H" + std::to_string(h) +
                            " is more than " + std::to_string(kY4mMaxPixels) + " pixels");
  }
  Y4mHeader& hd = r.header_;
  hd.width = int(w);
  hd.height = int(h);
  hd.luma_bytes = size_t(w) * size_t(h);
  if (chroma.rfind("mono", 0) == 0) {
    hd.chroma_bytes = 0;
  } else if (chroma.rfind("420", 0) == 0) {
    hd.chroma_bytes = 2 * size_t((w + 1) / 2) * size_t((h + 1) / 2);
  } else {
    return fail(ENOTSUP, "replay: '" + nm + "' has chroma C" + chroma + " (supported: mono, 420)");
  }
  r.data_start_ = in.tellg();
  const uint64_t header_bytes = line.size() + 1;
  const uint64_t frame_bytes = hd.luma_bytes + hd.chroma_bytes + 6;  // "FRAME\n"
  if (stream_bytes < header_bytes || stream_bytes - header_bytes < frame_bytes) {
    return fail(EINVAL, "replay: '" + nm + "' declares " + std::to_string(w) + "x" + std::to_string(h) +
                            " frames but holds only " + std::to_string(stream_bytes - header_bytes) +
                            " bytes after its header");
  }
  return r;
}

Result<bool> Y4mReader::read_frame(std::istream& in, uint8_t* luma) {
  if (broken_) return false;
  std::string tag;
  bool too_long = false;
  if (!read_line(in, tag, too_long)) return false;
  const std::string where = "replay: '" + name_ + "' frame " + std::to_string(frame_);
  if (too_long || tag.rfind("FRAME", 0) != 0) {
    broken_ = true;
    return fail(EBADMSG, where + ": missing FRAME tag");
  }
  in.read(reinterpret_cast<char*>(luma), std::streamsize(header_.luma_bytes));
  if (size_t(in.gcount()) != header_.luma_bytes) {
    broken_ = true;
    return fail(EBADMSG, where + ": truncated (the file is cut inside this frame)");
  }
  in.ignore(std::streamsize(header_.chroma_bytes));
  if (size_t(in.gcount()) != header_.chroma_bytes) {
    broken_ = true;
    return fail(EBADMSG, where + ": truncated (the file is cut inside this frame)");
  }
  ++frame_;
  return true;
}

}  // namespace facet::hal
