#include "facet/hal/error.h"

#include <cstring>

namespace facet {

std::string errno_name(int code) {
  switch (code) {
    case EPERM: return "EPERM";
    case ENOENT: return "ENOENT";
    case EIO: return "EIO";
    case EBADF: return "EBADF";
    case EAGAIN: return "EAGAIN";
    case ENOMEM: return "ENOMEM";
    case EACCES: return "EACCES";
    case EBUSY: return "EBUSY";
    case EEXIST: return "EEXIST";
    case ENODEV: return "ENODEV";
    case ENXIO: return "ENXIO";
    case EPIPE: return "EPIPE";
    case ENOTTY: return "ENOTTY";
    case EINTR: return "EINTR";
    case ENOTDIR: return "ENOTDIR";
    case EISDIR: return "EISDIR";
    case EINVAL: return "EINVAL";
    case ENOSPC: return "ENOSPC";
    case ERANGE: return "ERANGE";
    case ENOSYS: return "ENOSYS";
    case ENODATA: return "ENODATA";
    case ETIMEDOUT: return "ETIMEDOUT";
    case ENOTSUP: return "ENOTSUP";
    case EPROTO: return "EPROTO";
    case EBADMSG: return "EBADMSG";
    case EOVERFLOW: return "EOVERFLOW";
    case ESHUTDOWN: return "ESHUTDOWN";
    case ECANCELED: return "ECANCELED";
    case EADDRINUSE: return "EADDRINUSE";
    case EADDRNOTAVAIL: return "EADDRNOTAVAIL";
    case ENETUNREACH: return "ENETUNREACH";
    case EHOSTUNREACH: return "EHOSTUNREACH";
    case ECONNREFUSED: return "ECONNREFUSED";
    case ENOEXEC: return "ENOEXEC";
    case E2BIG: return "E2BIG";
    case EFBIG: return "EFBIG";
    case EILSEQ: return "EILSEQ";
    case EKEYREJECTED: return "EKEYREJECTED";
    case EMEDIUMTYPE: return "EMEDIUMTYPE";
    default: return "E" + std::to_string(code);
  }
}

std::string Error::to_string() const { return errno_name(code) + ": " + message; }

}  // namespace facet
