// Domains, their configuration and Cyclone's log; contracts in rgbdflow/dds/domain.hpp.
#include <rgbdflow/dds/domain.hpp>

#include <dds/ddsrt/log.h>
#include <dds/ddsrt/retcode.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <string_view>

namespace rgbdflow::dds {

namespace {

// What Cyclone logs while this thread creates a domain (errors for the exception, the ports).
struct Capture {
  std::vector<std::string> messages;
  std::optional<int> discovery_port;
};
std::mutex capture_mutex;
Capture* capture = nullptr;  // guarded by capture_mutex; set while a domain is being created

std::string trimmed(const char* text, std::size_t size) {
  std::string s(text, size);
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  return s;
}

// Cyclone's "deserialization TOPIC/TYPE failed" warnings, per topic (domain.hpp). Not per domain:
// Cyclone 0.10 logs them with domid 0 whatever the domain.
std::mutex failures_mutex;
std::map<std::string, std::uint64_t>& failures() {
  static std::map<std::string, std::uint64_t> m;
  return m;
}

// "...: deserialization rt/a/k0/estimate/rgbdflow_msgs::msg::dds_::CameraEstimate_ failed (...)":
// the topic is what precedes the last '/' (type names have no '/', topic names do).
void count_deserialization_failure(const std::string& msg) {
  static constexpr std::string_view kStart = ": deserialization ", kEnd = " failed";
  const auto at = msg.find(kStart);
  if (at == std::string::npos) return;
  const auto from = at + kStart.size();
  const auto end = msg.find(kEnd, from);
  if (end == std::string::npos) return;
  const auto slash = msg.rfind('/', end);
  if (slash == std::string::npos || slash < from) return;
  std::lock_guard lock(failures_mutex);
  ++failures()[msg.substr(from, slash - from)];
}

void log_to_spdlog(void*, const dds_log_data_t* d) {
  const std::string msg = trimmed(d->message, d->size);
  {
    std::lock_guard lock(capture_mutex);
    if (capture && (d->priority & (DDS_LC_FATAL | DDS_LC_ERROR | DDS_LC_WARNING))) capture->messages.push_back(msg);
  }
  if (d->priority & DDS_LC_WARNING) count_deserialization_failure(msg);
  if (d->priority & (DDS_LC_FATAL | DDS_LC_ERROR))
    spdlog::error("cyclonedds: {}", msg);
  else if (d->priority & DDS_LC_WARNING)
    spdlog::warn("cyclonedds: {}", msg);
  else
    spdlog::debug("cyclonedds: {}", msg);
}

// The trace of the built-in configuration (Verbosity config, only while a domain is created):
// "rtps_init: uc ports: disc 7410 data 7411" says which participant index was taken.
void trace_ports(void*, const dds_log_data_t* d) {
  const std::string msg = trimmed(d->message, d->size);
  int disc = 0, data = 0;
  const auto at = msg.find("uc ports: disc");
  if (at != std::string::npos && std::sscanf(msg.c_str() + at, "uc ports: disc %d data %d", &disc, &data) == 2) {
    std::lock_guard lock(capture_mutex);
    if (capture) capture->discovery_port = disc;
  }
}

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::mutex registry_mutex;
std::map<std::uint32_t, std::weak_ptr<Domain>>& registry() {
  static std::map<std::uint32_t, std::weak_ptr<Domain>> r;
  return r;
}

}  // namespace

void install_log_sink() {
  static std::once_flag once;
  std::call_once(once, [] { dds_set_log_sink(log_to_spdlog, nullptr); });
}

std::uint64_t deserialization_failures(const std::string& topic) {
  std::lock_guard lock(failures_mutex);
  const auto it = failures().find(topic);
  return it == failures().end() ? 0 : it->second;
}

std::string retcode_text(dds_return_t rc) { return fmt::format("{} ({})", dds_strretcode(rc), rc); }

bool is_loopback_address(const std::string& peer) {
  std::string host = peer;
  if (host.starts_with('[')) {
    host = host.substr(1, host.find(']') == std::string::npos ? std::string::npos : host.find(']') - 1);
  } else if (std::count(host.begin(), host.end(), ':') == 1) {
    host = host.substr(0, host.find(':'));
  }
  return host.starts_with("127.") || host == "localhost" || host == "::1";
}

std::string default_config_xml(const TransportOptions& o) {
  std::string iface = o.interface_address;
  if (iface.empty()) {
    bool all_loopback = true;
    for (const auto& p : o.peers) all_loopback = all_loopback && is_loopback_address(p);
    if (all_loopback) iface = "127.0.0.1";
  }
  std::ostringstream x;
  x << "<CycloneDDS><Domain Id=\"any\"><General>";
  if (!iface.empty()) x << "<Interfaces><NetworkInterface address=\"" << xml_escape(iface) << "\"/></Interfaces>";
  x << "<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
    << "<MaxAutoParticipantIndex>" << o.max_participant_index << "</MaxAutoParticipantIndex><Peers>";
  for (const auto& p : o.peers) x << "<Peer address=\"" << xml_escape(p) << "\"/>";
  // Verbosity config only while the domain starts (our trace sink reads the ports it chose); the
  // trace file is never written.
  x << "</Peers></Discovery><Tracing><Verbosity>config</Verbosity><OutputFile>/dev/null</OutputFile></Tracing>"
    << "</Domain></CycloneDDS>";
  return x.str();
}

std::shared_ptr<Domain> Domain::acquire(const TransportOptions& o) {
  install_log_sink();
  std::string xml, source;
  if (o.config_file.empty()) {
    xml = default_config_xml(o);
    source = "the built-in configuration";
  } else {
    source = "config file " + o.config_file.string();
    std::ifstream in(o.config_file);
    if (!in)
      throw std::runtime_error(fmt::format("dds: cannot read the Cyclone config file {}", o.config_file.string()));
    std::ostringstream s;
    s << in.rdbuf();
    xml = s.str();
    if (xml.find('<') == std::string::npos)
      throw std::runtime_error(fmt::format("dds: the Cyclone config file {} holds no XML", o.config_file.string()));
  }

  std::lock_guard lock(registry_mutex);
  auto& slot = registry()[o.domain_id];
  if (auto existing = slot.lock()) {
    if (existing->xml_ == xml) return existing;
    throw std::runtime_error(
        fmt::format("dds: domain {} is already in use in this process with {}; this stage asks for {} (all dds "
                    "stages of a process on one domain must use the same domain settings)",
                    o.domain_id, existing->source_, source));
  }

  Capture cap;
  {
    std::lock_guard c(capture_mutex);
    capture = &cap;
  }
  if (o.config_file.empty()) dds_set_trace_sink(trace_ports, nullptr);
  const dds_entity_t h = dds_create_domain(o.domain_id, xml.c_str());
  if (o.config_file.empty()) dds_set_trace_sink(nullptr, nullptr);
  {
    std::lock_guard c(capture_mutex);
    capture = nullptr;
  }
  if (h == DDS_RETCODE_PRECONDITION_NOT_MET && cap.messages.empty()) {
    // The domain exists in this process already, made by another copy of this library (another
    // plugin, or a program linking rgbdflow_dds itself) or implicitly by a participant: join it.
    spdlog::warn(
        "dds: domain {} was created elsewhere in this process (another module); joining it with its configuration, "
        "not {}",
        o.domain_id, source);
    auto d = std::shared_ptr<Domain>(new Domain());
    d->id_ = o.domain_id;
    d->xml_ = std::move(xml);
    d->source_ = "the configuration of the module that created it";
    slot = d;
    return d;
  }
  if (h < 0) {
    std::string why;
    for (const auto& m : cap.messages) why += (why.empty() ? "" : "; ") + m;
    throw std::runtime_error(fmt::format("dds: cannot create domain {} with {}: {}{}", o.domain_id, source,
                                         retcode_text(h), why.empty() ? "" : ": " + why));
  }
  auto d = std::shared_ptr<Domain>(new Domain());
  d->id_ = o.domain_id;
  d->handle_ = h;
  d->xml_ = std::move(xml);
  d->source_ = std::move(source);
  if (cap.discovery_port) {
    d->discovery_port_ = cap.discovery_port;
    d->participant_index_ = (*cap.discovery_port - 7400 - 250 * static_cast<int>(o.domain_id) - 10) / 2;
    if (*d->participant_index_ > 0)
      spdlog::info(
          "dds: domain {}: participant index {} (unicast ports {}/{}); indices below it were taken by other "
          "processes or sockets on this host",
          o.domain_id, *d->participant_index_, *cap.discovery_port, *cap.discovery_port + 1);
    else
      spdlog::debug("dds: domain {}: participant index 0 (unicast ports {}/{})", o.domain_id, *cap.discovery_port,
                    *cap.discovery_port + 1);
  }
  slot = d;
  return d;
}

Domain::~Domain() {
  // Under the registry's lock, so that an acquire() of the same id never races the deletion.
  std::lock_guard lock(registry_mutex);
  if (handle_ > 0) dds_delete(handle_);
}

}  // namespace rgbdflow::dds
