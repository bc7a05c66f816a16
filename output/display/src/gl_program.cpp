// GLSL ES program helpers (gl_program.h).
#include "gl_program.h"

#include <string>

namespace facet::output::display {

// `src`: the source's pieces, in order (a shared prelude, then the shader).
Result<GLuint> compile(GLenum type, std::initializer_list<const char*> src, const char* what) {
  GLuint s = glCreateShader(type);
  glShaderSource(s, GLsizei(src.size()), src.begin(), nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[2048] = {};
    glGetShaderInfoLog(s, sizeof log, nullptr, log);
    glDeleteShader(s);
    return fail(EIO, std::string("renderer: shader ") + what + " does not compile: " + log);
  }
  return s;
}

Result<Program> link(std::initializer_list<const char*> vs_src, const char* fs_src, const char* what) {
  auto vs = compile(GL_VERTEX_SHADER, vs_src, what);
  if (!vs) return unexpected(vs.error());
  auto fs = compile(GL_FRAGMENT_SHADER, {fs_src}, what);
  if (!fs) {
    glDeleteShader(*vs);
    return unexpected(fs.error());
  }
  Program p{glCreateProgram()};
  glAttachShader(p.id, *vs);
  glAttachShader(p.id, *fs);
  glLinkProgram(p.id);
  glDeleteShader(*vs);
  glDeleteShader(*fs);
  GLint ok = 0;
  glGetProgramiv(p.id, GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[2048] = {};
    glGetProgramInfoLog(p.id, sizeof log, nullptr, log);
    glDeleteProgram(p.id);
    return fail(EIO, std::string("renderer: program ") + what + " does not link: " + log);
  }
  return p;
}

}  // namespace facet::output::display
