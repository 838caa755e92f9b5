// dds_capture_pose OUT_DIR: publishes one FusedEstimate through dds.publish_pose (the built
// plugin, StageRunner), takes the serialized samples from the wire with readers of its own
// (dds_takecdr) and writes OUT_DIR/pose.cdr and OUT_DIR/tf_static.cdr (encapsulation header + CDR
// payload) and OUT_DIR/expected.json: the values a ROS 2 decoder must find, written out by hand
// here from the FusedEstimate and from the rig's axis-angle rotations (not through the plugin's
// conversions). The tf_static reader joins late (after the stage has written its one message), so
// the sample also shows that the topic is transient local. decode_pose_test.sh runs it and then
// decode_pose.mjs. Exit 0 on success, 1 with a message otherwise.
#include <rgbdflow/dds/entities.hpp>
#include <dds/ddsi/ddsi_serdata.h>
#include <rgbdflow/messages.hpp>
#include <rgbdflow/testing/stage_runner.hpp>

#include <unistd.h>
#include <plugin_registry.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <thread>

namespace {

// R of a rotation by `angle` about the unit `axis` (Rodrigues: cos a I + sin a [n]x + (1 - cos a) n n^T),
// as a rig JSON matrix with every digit a double needs (%.17g).
std::string rotation_json(const double n[3], double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  const double cross[3][3] = {{0, -n[2], n[1]}, {n[2], 0, -n[0]}, {-n[1], n[0], 0}};
  std::string out = "[";
  for (int r = 0; r < 3; ++r) {
    out += r ? ",[" : "[";
    for (int k = 0; k < 3; ++k) {
      const double v = (r == k ? c : 0.0) + s * cross[r][k] + (1 - c) * n[r] * n[k];
      char buf[40];
      std::snprintf(buf, sizeof buf, "%s%.17g", k ? "," : "", v);
      out += buf;
    }
    out += "]";
  }
  return out + "]";
}

// The serialized samples on `reader` written by a participant of this process other than `own`
// (the stage's: rt/tf_static is not under the test's topic prefix, so another test process that
// shares the domain id could publish on it too), waiting up to 10 s for the first.
std::vector<std::uint8_t> take_from_this_process(dds_entity_t reader, dds_entity_t own, std::uint32_t domain) {
  dds_instance_handle_t own_handle = 0;
  dds_get_instance_handle(own, &own_handle);
  for (int i = 0; i < 1000; ++i) {
    struct ddsi_serdata* sd = nullptr;
    dds_sample_info_t si;
    if (dds_takecdr(reader, &sd, 1, &si, DDS_ANY_STATE) == 1 && sd) {
      std::vector<std::uint8_t> bytes(ddsi_serdata_size(sd));
      ddsi_serdata_to_ser(sd, 0, bytes.size(), bytes.data());
      ddsi_serdata_unref(sd);
      bool ours = false;
      if (dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(reader, si.publication_handle)) {
        dds_entity_t pps[16];
        const dds_return_t n = dds_lookup_participant(domain, pps, 16);
        for (dds_return_t k = 0; k < n; ++k) {
          dds_instance_handle_t h = 0;
          if (dds_get_instance_handle(pps[k], &h) == 0 && h != own_handle && h == ep->participant_instance_handle)
            ours = true;
        }
        dds_builtintopic_free_endpoint(ep);
      }
      if (si.valid_data && ours) return bytes;
      continue;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return {};
}

void write_file(const std::filesystem::path& p, const std::vector<std::uint8_t>& bytes) {
  std::ofstream(p, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

}  // namespace

int main(int argc, char** argv) {
  using namespace rgbdflow;
  if (argc != 2) {
    std::cerr << "usage: dds_capture_pose OUT_DIR\n";
    return 1;
  }
  const std::filesystem::path out = argv[1];
  std::filesystem::create_directories(out);
  const int domain = 1 + static_cast<int>(::getpid() % 200);
  const std::string prefix = "rgbdflow_cdr_" + std::to_string(::getpid());
  try {
    dds::TransportOptions t;
    t.domain_id = static_cast<std::uint32_t>(domain);
    dds::Participant p(t);
    dds::Reader<dds::RosPoseWithCovarianceStamped> reader(p, "rt/" + prefix + "/fused_pose", dds::Qos{});

    // Two cameras: k0 turned 90 degrees about z, k1 by 2 rad about (1, -2, 3) / sqrt(14) (no
    // symmetry, so a transposed R, an inverted transform or another quaternion order gives other
    // numbers). camera_to_world is the camera's pose in the world: it maps camera points into it.
    const double z_axis[3] = {0, 0, 1};
    const double k1_axis[3] = {1 / std::sqrt(14.0), -2 / std::sqrt(14.0), 3 / std::sqrt(14.0)};
    const double pi = std::acos(-1.0);
    auto rig = testing::make_rig(R"({"name": "two", "cameras": [)" +
                                 testing::camera_json("k0", rotation_json(z_axis, pi / 2), "[0.5,-1.25,2]") + ", " +
                                 testing::camera_json("k1", rotation_json(k1_axis, 2.0), "[-0.75,3.125,1.0625]") +
                                 "]}");
    testing::StageRunner pub(testing::plugin_registry("librgbdflow-dds.so"), "dds.publish_pose",
                             {{"domain_id", domain}, {"topic_prefix", prefix}, {"frame_id", "world"}}, rig);
    auto f = std::make_shared<FusedEstimate>();
    f->valid = true;
    f->stamp = 1234.25;
    f->position = {1.0625, -0.5, 0.1234567890123};
    f->P << 4e-6, 1e-7, -2e-7,  //
        1e-7, 9e-6, 3e-7,       //
        -2e-7, 3e-7, 2.5e-5;
    f->orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.75, Eigen::Vector3d(0.2, 0.3, 0.9).normalized()));
    pub.input("fused", f).run(0);

    // A late joiner of /tf_static, with tf2_ros's QoS (reliable, transient local, KEEP_LAST 1):
    // the stage wrote its one message at configure, before this reader existed.
    dds::Qos tf_qos;
    tf_qos.durability = dds::Durability::kTransientLocal;
    tf_qos.history_depth = 1;
    dds::Reader<dds::RosTFMessage> tf_reader(p, "rt/tf_static", tf_qos);
    const std::vector<std::uint8_t> tf_bytes = take_from_this_process(tf_reader.get(), p.get(), t.domain_id);
    if (tf_bytes.empty()) {
      std::cerr << "dds_capture_pose: no tf_static sample of this process arrived within 10 s (late joiner)\n";
      return 1;
    }
    write_file(out / "tf_static.cdr", tf_bytes);

    std::vector<std::uint8_t> bytes;
    for (int i = 0; i < 1000 && bytes.empty(); ++i) {
      bytes = dds::take_serialized(reader.get());
      if (bytes.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (bytes.empty()) {
      std::cerr << "dds_capture_pose: no sample arrived within 10 s\n";
      return 1;
    }
    write_file(out / "pose.cdr", bytes);

    // The expected values, from the FusedEstimate: covariance rows 0..2 / columns 0..2 = P,
    // orientation diagonal = 1e6 (the stage's default), everything else 0; quaternion x y z w.
    nlohmann::json cov = nlohmann::json::array();
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) cov.push_back(r < 3 && c < 3 ? f->P(r, c) : (r == c ? 1e6 : 0.0));
    const Eigen::Quaterniond q = f->orientation.normalized();
    const nlohmann::json expected = {
        {"header", {{"stamp", {{"sec", 1234}, {"nanosec", 250000000}}}, {"frame_id", "world"}}},
        {"pose",
         {{"pose",
           {{"position", {{"x", f->position.x()}, {"y", f->position.y()}, {"z", f->position.z()}}},
            {"orientation", {{"x", q.x()}, {"y", q.y()}, {"z", q.z()}, {"w", q.w()}}}}},
          {"covariance", cov}}},
        // tf2_msgs/TFMessage: one TransformStamped per rig camera, in rig order. ROS convention
        // (geometry_msgs/TransformStamped): the transform from header.frame_id (parent, the
        // stage's frame_id) to child_frame_id (the camera id), i.e. the child's pose in the
        // parent: translation = the camera's position in the world (camera_to_world.T), rotation
        // = camera_to_world.R as a quaternion in ROS order x y z w. The expected quaternions come
        // from the axis-angle pairs above, q = (n sin(a/2), cos(a/2)), not from the matrices; a
        // rotation has two quaternions, q and -q, and these are the ones with w > 0 (Eigen's
        // from a matrix with positive trace). Static transforms are stamped 0 (valid at all
        // times).
        {"tf_static",
         {{"transforms",
           {{{"header", {{"stamp", {{"sec", 0}, {"nanosec", 0}}}, {"frame_id", "world"}}},
             {"child_frame_id", "k0"},
             {"transform",
              {{"translation", {{"x", 0.5}, {"y", -1.25}, {"z", 2.0}}},
               {"rotation", {{"x", 0.0}, {"y", 0.0}, {"z", std::sin(pi / 4)}, {"w", std::cos(pi / 4)}}}}}},
            {{"header", {{"stamp", {{"sec", 0}, {"nanosec", 0}}}, {"frame_id", "world"}}},
             {"child_frame_id", "k1"},
             {"transform",
              {{"translation", {{"x", -0.75}, {"y", 3.125}, {"z", 1.0625}}},
               {"rotation",
                {{"x", k1_axis[0] * std::sin(1.0)},
                 {"y", k1_axis[1] * std::sin(1.0)},
                 {"z", k1_axis[2] * std::sin(1.0)},
                 {"w", std::cos(1.0)}}}}}}}}}}};
    std::ofstream(out / "expected.json") << expected.dump(2) << '\n';
    std::cout << "dds_capture_pose: " << bytes.size() << " bytes -> " << (out / "pose.cdr").string() << ", "
              << tf_bytes.size() << " bytes -> " << (out / "tf_static.cdr").string() << '\n';
  } catch (const std::exception& e) {
    std::cerr << "dds_capture_pose: " << e.what() << '\n';
    return 1;
  }
  return 0;
}
