// rgbdflow/dds/domain.hpp: how a process joins a DDS domain (Cyclone DDS 0.10).
//
// A domain is process-global in Cyclone: its configuration is given once, when the first user of
// the domain id creates it, and every participant of that id in the process shares it (and its
// UDP ports). Domain::acquire() keeps one Domain per id, shared by every stage of the process; a
// second acquire with another configuration is refused with an error naming both sources. A
// domain created in the process by something else (another copy of this library: a program that
// links rgbdflow_dds and loads the dds plugin) is joined as it is, with a warning.
//
// The built-in configuration (default_config_xml) works on one host without any setting:
//   - multicast off (General/AllowMulticast false): discovery is unicast, to the Peers;
//   - Discovery/ParticipantIndex auto: each process of a host takes the next free index, so its
//     unicast ports are 7400 + 250 D + 10 + 2 I (discovery) and + 11 + 2 I (data) for domain D,
//     index I; an index whose ports are taken (another process, or anything else) is skipped, and
//     acquire() logs the index and ports it got. At most max_participant_index + 1 processes per
//     host and domain find each other (the peers are probed on the ports of indices 0..max);
//   - Discovery/Peers: every peer address (default 127.0.0.1; list every host of the rig, this one
//     included, for several hosts);
//   - the network interface: `interface_address` when set, 127.0.0.1 when every peer is a loopback
//     address, else Cyclone's own choice.
// A Cyclone XML file (`config_file`) replaces the built-in configuration entirely.
//
// Cyclone's warnings and errors go to spdlog ("cyclonedds: ..."); those logged while a domain is
// created are part of the error when creation fails (bad XML, unknown interface, ports taken).
#pragma once

#include <dds/dds.h>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace rgbdflow::dds {

// The domain and discovery settings shared by every dds.* stage.
struct TransportOptions {
  std::uint32_t domain_id = 0;                  // DDS domain (ROS_DOMAIN_ID), 0..232
  std::vector<std::string> peers{"127.0.0.1"};  // unicast discovery peers (host or IP[:port])
  std::string interface_address;                // "" = 127.0.0.1 if all peers are loopback, else auto
  int max_participant_index = 20;               // highest automatic participant index probed
  std::filesystem::path config_file;            // a Cyclone XML file instead of the built-in one
};

// The built-in configuration for `o` (a <CycloneDDS><Domain> document; config_file is ignored).
std::string default_config_xml(const TransportOptions& o);

// Whether a peer address is a loopback one (127.x.y.z, localhost, ::1), with or without :port.
bool is_loopback_address(const std::string& peer);

class Domain {
 public:
  // The process's domain `o.domain_id`, created on first use with o's configuration (the file's
  // text, or the built-in one). Throws std::runtime_error naming the file (or "the built-in
  // configuration") and Cyclone's own messages when the domain cannot be created, and when the
  // domain already exists in this process with another configuration.
  static std::shared_ptr<Domain> acquire(const TransportOptions& o);
  ~Domain();
  Domain(const Domain&) = delete;
  Domain& operator=(const Domain&) = delete;

  std::uint32_t id() const { return id_; }
  // Where the configuration came from ("the built-in configuration" or the file).
  const std::string& source() const { return source_; }
  // The automatic participant index Cyclone chose and its unicast discovery port, when it said
  // (built-in configuration: always).
  std::optional<int> participant_index() const { return participant_index_; }
  std::optional<int> discovery_port() const { return discovery_port_; }

 private:
  Domain() = default;
  std::uint32_t id_ = 0;
  dds_entity_t handle_ = 0;
  std::string xml_, source_;
  std::optional<int> participant_index_, discovery_port_;
};

// Routes Cyclone's log to spdlog (idempotent; acquire() calls it).
void install_log_sink();

// Samples that arrived from the network on `topic` (in any domain of the process: Cyclone 0.10's
// log names no domain for them) and that Cyclone dropped
// because their bytes are not a valid encoding of the reader's type (a malformed or truncated
// sample, a writer of another layout under the same type name). Cyclone 0.10 drops them while
// deserialising (the reader's sertype normalises the CDR), before they reach any reader cache:
// no status, no listener and no sample counts them; its only trace is the warning
// "data(application, vendor V): GUID #SEQ: deserialization TOPIC/TYPE failed (REASON)" of
// q_receive.c. The log sink counts those warnings per topic since the process started
// (the count needs Cyclone's warnings, which go to the log sink unless a config file turns them
// off). Samples of a writer in this process are converted locally and their warning names no
// topic ("local: deserialization TYPE failed in type conversion"): not counted here.
std::uint64_t deserialization_failures(const std::string& topic);

// A readable message for a Cyclone return code: "Bad Parameter (-3)".
std::string retcode_text(dds_return_t rc);

}  // namespace rgbdflow::dds
