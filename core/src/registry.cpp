#include <rgbdflow/registry.hpp>

#include <fmt/format.h>
#include <boost/dll/import.hpp>
#include <boost/dll/runtime_symbol_info.hpp>
#include <boost/dll/shared_library.hpp>

#include <elf.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <set>

namespace rgbdflow {

namespace fs = std::filesystem;

Registry::Registry() = default;
Registry::~Registry() = default;

void Registry::add(StageFactory create, const StageInfo& info, std::string origin) {
  if (entries_.count(info.name))
    throw std::invalid_argument(
        fmt::format("stage '{}' is already defined by {}", info.name, entries_.at(info.name).origin));
  entries_.emplace(info.name, Entry{nullptr, info, std::move(create), std::move(origin)});
}

namespace {

template <typename T>
bool read_at(std::ifstream& in, std::uint64_t offset, T& out) {
  in.seekg(static_cast<std::streamoff>(offset));
  return static_cast<bool>(in.read(reinterpret_cast<char*>(&out), sizeof out));
}

// Why `file` must not be handed to dlopen, or "" when it may: dlopen maps a library without
// reading it whole, so a file cut short (a copy interrupted, a full disk) would fault with
// SIGBUS when the loader touches a page past its end, killing the program instead of failing.
// Checked: a regular file (after following symlinks; a loop or a dangling link is refused), an
// ELF header of this machine's class and byte order, a shared object, and the program and
// section header tables and every loadable segment inside the file.
std::string check_library_file(const fs::path& file) {
  std::error_code ec;
  const fs::file_status st = fs::status(file, ec);
  if (ec) return fmt::format("cannot be examined: {}", ec.message());
  if (!fs::is_regular_file(st)) return "not a regular file (after following symlinks)";
  const std::uintmax_t size = fs::file_size(file, ec);
  if (ec) return fmt::format("cannot be examined: {}", ec.message());
  if (size < sizeof(Elf64_Ehdr)) return fmt::format("not a shared library: {} bytes, shorter than an ELF header", size);
  std::ifstream in(file, std::ios::binary);
  Elf64_Ehdr eh{};
  if (!in || !read_at(in, 0, eh)) return "cannot be read";
  if (std::memcmp(eh.e_ident, ELFMAG, SELFMAG) != 0) return "not a shared library (no ELF header)";
  if (eh.e_ident[EI_CLASS] != ELFCLASS64 || eh.e_ident[EI_DATA] != ELFDATA2LSB)
    return "an ELF file of another machine class or byte order";
  if (eh.e_type != ET_DYN) return "an ELF file but not a shared library";
  const auto within = [size](std::uint64_t off, std::uint64_t len) { return off <= size && len <= size - off; };
  if (eh.e_phentsize != sizeof(Elf64_Phdr) || !within(eh.e_phoff, std::uint64_t{eh.e_phnum} * eh.e_phentsize))
    return fmt::format("truncated or damaged: its program headers lie outside the file ({} bytes)", size);
  if (eh.e_shnum != 0 && !within(eh.e_shoff, std::uint64_t{eh.e_shnum} * eh.e_shentsize))
    return fmt::format("truncated: its section headers lie past the end of the file ({} bytes)", size);
  for (std::uint16_t i = 0; i < eh.e_phnum; ++i) {
    Elf64_Phdr ph{};
    if (!read_at(in, eh.e_phoff + std::uint64_t{i} * sizeof ph, ph)) return "cannot be read";
    if (ph.p_type == PT_LOAD && !within(ph.p_offset, ph.p_filesz))
      return fmt::format("truncated: a loadable segment ends at byte {}, past the end of the file ({} bytes)",
                         ph.p_offset + ph.p_filesz, size);
  }
  return {};
}

}  // namespace

void Registry::load_directory(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return;
  std::vector<fs::path> libs;
  // Every entry named *.so, whatever it is: load_library checks it and records why it is refused
  // (a symlink loop or a folder named x.so is reported, not fatal).
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
    if (it->path().extension() == ".so") libs.push_back(it->path());
  std::sort(libs.begin(), libs.end());
  for (const auto& lib : libs) load_library(lib);
}

bool Registry::load_library(const fs::path& file) {
  auto reject = [&](std::string reason) {
    rejections_.push_back({file, std::move(reason)});
    return false;
  };
  if (std::string why = check_library_file(file); !why.empty()) return reject(std::move(why));
  std::error_code ec;
  const fs::path canonical = fs::weakly_canonical(file, ec);
  if (ec) return reject(fmt::format("cannot be examined: {}", ec.message()));
  if (std::find(loaded_.begin(), loaded_.end(), canonical) != loaded_.end()) return true;
  std::shared_ptr<boost::dll::shared_library> lib;
  try {
    lib = std::make_shared<boost::dll::shared_library>(
        canonical.string(), boost::dll::load_mode::rtld_local | boost::dll::load_mode::rtld_now);
  } catch (const std::exception& e) {
    return reject(fmt::format("cannot be loaded: {}", e.what()));
  }
  if (!lib->has("rgbdflow_plugin_abi") || !lib->has("rgbdflow_plugin_manifest"))
    return reject("not an rgbdflow plugin (no rgbdflow_plugin_abi / rgbdflow_plugin_manifest symbol)");
  const std::uint32_t abi = lib->get_alias<const std::uint32_t>("rgbdflow_plugin_abi");
  if (abi != kAbiVersion)
    return reject(fmt::format("ABI mismatch: built for rgbdflow ABI {}, this rgbdflow has ABI {}; rebuild the plugin",
                              abi, kAbiVersion));
  auto manifest_fn = lib->get_alias<const PluginManifest*()>("rgbdflow_plugin_manifest");
  const PluginManifest* manifest = manifest_fn();
  std::vector<std::pair<StageInfo, StageFactory>> stages;
  std::set<std::string> own;
  for (const auto& s : manifest->stages) {
    // A broken declaration (a rule naming an undeclared parameter, a port declared twice) throws
    // here: that library is rejected, the rest of the registry works.
    StageInfo info("", "");
    try {
      info = s.info();
    } catch (const std::exception& e) {
      return reject(fmt::format("a stage's declaration is broken: {}", e.what()));
    }
    if (auto it = entries_.find(info.name); it != entries_.end())
      return reject(fmt::format("stage '{}' is defined twice: already by {}", info.name, it->second.origin));
    if (!own.insert(info.name).second)
      return reject(fmt::format("stage '{}' is defined twice in this library", info.name));
    stages.emplace_back(std::move(info), s.create);
  }
  for (auto& [info, create] : stages) {
    const std::string name = info.name;
    entries_.emplace(name, Entry{lib, std::move(info), std::move(create), canonical.string()});
  }
  loaded_.push_back(canonical);
  return true;
}

const Registry::Entry* Registry::find(const std::string& stage) const {
  auto it = entries_.find(stage);
  return it == entries_.end() ? nullptr : &it->second;
}

std::shared_ptr<Stage> Registry::create(const std::string& stage) const {
  const Entry* e = find(stage);
  if (!e) throw std::invalid_argument(fmt::format("no stage '{}'", stage));
  std::unique_ptr<Stage> s = e->create();
  // The deleter holds the library: its code (the stage's destructor) stays mapped until then.
  std::shared_ptr<void> lib = e->library;
  return std::shared_ptr<Stage>(s.release(), [lib](Stage* p) { delete p; });
}

std::vector<std::string> Registry::names() const {
  std::vector<std::string> n;
  for (const auto& [k, v] : entries_) n.push_back(k);
  return n;
}

std::vector<fs::path> Registry::default_search_path() {
  std::vector<fs::path> dirs;
  if (const char* env = std::getenv("RGBDFLOW_PLUGIN_PATH")) {
    std::string s = env;
    std::size_t start = 0;
    while (start <= s.size()) {
      const std::size_t end = std::min(s.find(':', start), s.size());
      if (end > start) dirs.emplace_back(s.substr(start, end - start));
      start = end + 1;
    }
  }
  boost::dll::fs::error_code ec;
  const fs::path exe_dir = fs::path(boost::dll::program_location(ec).string()).parent_path();
  if (!ec) {
    dirs.push_back((exe_dir / ".." / "plugins").lexically_normal());
    dirs.push_back((exe_dir / ".." / "lib" / "rgbdflow" / "plugins").lexically_normal());
  }
  return dirs;
}

}  // namespace rgbdflow
