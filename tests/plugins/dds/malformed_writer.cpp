// dds_malformed_writer DOMAIN TOPIC CAMERA: writes, on TOPIC (an rgbdflow_msgs CameraEstimate_ topic),
// three valid estimates of CAMERA (ticks 0, 1, 2, stamps tick / 30 s) and between them two samples
// whose bytes are not a CDR encoding of CameraEstimate_: they come from a writer of another
// layout (std_msgs Header_: stamp and a string, 15 bytes of payload) registered under
// CameraEstimate_'s type name and without XTypes type information, so Cyclone matches it to
// CameraEstimate_ readers by name alone and the reader's side meets a truncated sample. A process
// of its own, so the samples cross the network path (loopback UDP) as an edge's would. Waits for
// the test's reader to match both writers first (10 s at most) and for its acknowledgements after.
// Exit 0 when all five were written and acknowledged, 2 when a writer never matched, 1 otherwise.
#include <rgbdflow/dds/convert.hpp>
#include <rgbdflow/dds/entities.hpp>

#include <chrono>
#include <cstdlib>
#include <iostream>
#include <string>
#include <thread>

extern "C" const dds_topic_descriptor_t std_msgs_msg_dds__Header__desc;

int main(int argc, char** argv) {
  using namespace rgbdflow;
  if (argc != 4) {
    std::cerr << "usage: dds_malformed_writer DOMAIN TOPIC CAMERA\n";
    return 1;
  }
  try {
    dds::TransportOptions t;
    t.domain_id = static_cast<std::uint32_t>(std::atoi(argv[1]));
    const std::string topic = argv[2], camera = argv[3];
    dds::Participant good_pp(t), bad_pp(t);
    dds::Writer<dds::CameraEstimateMsg> good(good_pp, topic, dds::Qos{});

    // The impostor: Header_'s layout under CameraEstimate_'s name, no type information.
    const dds_topic_descriptor_t& h_desc = std_msgs_msg_dds__Header__desc;
    const dds_topic_descriptor_t impostor{.m_size = h_desc.m_size,
                                          .m_align = h_desc.m_align,
                                          .m_flagset = 0,  // no DDS_TOPIC_XTYPES_METADATA
                                          .m_nkeys = 0,
                                          .m_typename = dds::TopicType<dds::CameraEstimateMsg>::descriptor().m_typename,
                                          .m_keys = nullptr,
                                          .m_nops = h_desc.m_nops,
                                          .m_ops = h_desc.m_ops,
                                          .m_meta = "",
                                          .type_information = {nullptr, 0},
                                          .type_mapping = {nullptr, 0},
                                          .restrict_data_representation = 0};
    dds::Entity bad_topic = dds::detail::make_topic(bad_pp, impostor, topic);
    dds::Entity bad = dds::detail::make_writer(bad_pp, bad_topic, dds::Qos{}, topic);

    for (int i = 0; i < 1000; ++i) {
      if (good.status().matched > 0 && dds::writer_status(bad.get()).matched > 0) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (good.status().matched == 0 || dds::writer_status(bad.get()).matched == 0) {
      std::cerr << "dds_malformed_writer: not matched within 10 s (valid writer " << good.status().matched
                << ", impostor " << dds::writer_status(bad.get()).matched << ", impostor incompatible "
                << dds::writer_status(bad.get()).incompatible << ")\n";
      return 2;
    }
    dds::RosHeader h{};
    h.stamp.sec = 0;
    h.stamp.nanosec = 40000000;
    h.frame_id = const_cast<char*>(camera.c_str());
    for (std::uint64_t tick = 0; tick < 3; ++tick) {
      if (tick > 0) dds::detail::write(bad.get(), &h, topic);
      TrackEstimate e;
      e.tick = tick;
      e.stamp = static_cast<double>(tick) / 30.0;
      e.valid = true;
      e.P = Eigen::Matrix<double, 6, 6>::Identity() * 1e-4;
      good.write(dds::to_camera_estimate(e, camera, 0));
    }
    const dds_return_t a = dds_wait_for_acks(good.get(), DDS_SECS(5));
    const dds_return_t b = dds_wait_for_acks(bad.get(), DDS_SECS(5));
    if (a != 0 || b != 0) {
      std::cerr << "dds_malformed_writer: not acknowledged: " << dds::retcode_text(a) << ", " << dds::retcode_text(b)
                << '\n';
      return 1;
    }
  } catch (const std::exception& e) {
    std::cerr << "dds_malformed_writer: " << e.what() << '\n';
    return 1;
  }
  return 0;
}
