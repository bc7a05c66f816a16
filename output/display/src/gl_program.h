#pragma once
// Private GLES 2 helpers shared by the avatar renderer and the prompt overlay: compiling and
// linking GLSL ES 1.00 programs. Require a current GLES 2 context; errors (EIO) carry GL's log.

#include <GLES2/gl2.h>

#include <initializer_list>

#include "facet/hal/error.h"

namespace facet::output::display {

struct Program {
  GLuint id = 0;
  GLint attr(const char* n) const { return glGetAttribLocation(id, n); }
  GLint uni(const char* n) const { return glGetUniformLocation(id, n); }
};

// `src`: the source's pieces, in order (a shared prelude, then the shader); `what` names it in errors.
Result<GLuint> compile(GLenum type, std::initializer_list<const char*> src, const char* what);
// A program of the vertex pieces `vs_src` and the fragment shader `fs_src`.
Result<Program> link(std::initializer_list<const char*> vs_src, const char* fs_src, const char* what);

}  // namespace facet::output::display
