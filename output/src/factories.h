#pragma once
// Factories of the built-in sinks (private to output/; registered by register_builtin_sinks()).

#include <nlohmann/json_fwd.hpp>

#include <memory>

#include "facet/output/sink.h"

namespace facet::output {

Result<std::unique_ptr<Sink>> make_file_sink(const nlohmann::json& options);
Result<std::unique_ptr<Sink>> make_hid_sink(const nlohmann::json& options);
Result<std::unique_ptr<Sink>> make_vmc_sink(const nlohmann::json& options);
Result<std::unique_ptr<Sink>> make_osf_sink(const nlohmann::json& options);
Result<std::unique_ptr<Sink>> make_ifm_sink(const nlohmann::json& options);
Result<std::unique_ptr<Sink>> make_opentrack_sink(const nlohmann::json& options);
// output/display/src/display_sink.cpp (the avatar renderer).
Result<std::unique_ptr<Sink>> make_display_sink(const nlohmann::json& options);

}  // namespace facet::output
