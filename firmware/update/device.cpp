#include "facet/firmware/update/device.h"

#include <algorithm>
#include <cstring>
#include <filesystem>

namespace facet::firmware::update {

namespace fs = std::filesystem;

Policy policy_for(const BoardProfile& board) {
  Policy p;
  p.board = board.name;
  p.trusted_keys = board.device.trusted_keys;
  if (board.update) {
    p.allow_downgrade = board.update->allow_downgrade;
    p.trial_boots = uint8_t(board.update->trial_boots);
  }
  return p;
}

Result<std::unique_ptr<UpdateDevice>> open_update_device(const BoardProfile& board) {
  if (!board.update) return fail(ENODEV, "update: board '" + board.name + "' has no update slots (board.json update)");
  auto d = std::make_unique<UpdateDevice>();
  const std::string paths[3] = {board.update->slot_a, board.update->slot_b, board.update->boot_state};
  for (int i = 0; i < 3; ++i) {
    auto io = open_file_io(paths[i], true);
    if (!io) return fail(io.error().code, "update: " + io.error().message);
    d->io[i] = std::move(*io);
  }
  d->slots = Slots{{d->io[0].get(), d->io[1].get()}, d->io[2].get()};
  d->policy = policy_for(board);
  return d;
}

Result<std::vector<std::string>> factory_reset(const std::string& user_config) {
  std::vector<std::string> removed;
  if (user_config.empty()) return removed;
  fs::path p(user_config);
  std::error_code ec;
  const std::string base = p.filename().string();
  if (!fs::exists(p.parent_path(), ec)) return removed;
  for (const auto& e : fs::directory_iterator(p.parent_path(), ec)) {
    const std::string n = e.path().filename().string();
    bool ours = n == base || n == base + ".bak" || n == base + ".tmp" || n == base + ".bak.tmp";
    if (!ours && n.rfind(base + ".v", 0) == 0) {
      const std::string rest = n.substr(base.size() + 2);
      ours = !rest.empty() && rest.find_first_not_of("0123456789") == std::string::npos;
    }
    if (!ours) continue;
    if (!fs::remove(e.path(), ec) && ec)
      return fail(ec.value(), "factory reset: cannot remove '" + e.path().string() + "': " + ec.message());
    removed.push_back(e.path().string());
  }
  std::sort(removed.begin(), removed.end());
  return removed;
}

}  // namespace facet::firmware::update
