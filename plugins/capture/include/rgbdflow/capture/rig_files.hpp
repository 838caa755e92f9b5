// rgbdflow/capture/rig_files.hpp: the rig files shipped in graphs/rigs/ (docs/rig-format.md).
//
// graphs/rigs/*.json are generated from these functions by rgbdflow_write_rigs (plugins/capture/
// tools) and committed; a test checks that the committed files equal what the functions give.
// The exceptions, lab5_calibrated.json and lab6_calibrated.json, are rgbdflow calibrate-rig's.
#pragma once

#include <rgbdflow/rig.hpp>

#include <nlohmann/json.hpp>

#include <map>
#include <string>
#include <vector>

namespace rgbdflow::capture {

// The five-Kinect lab (sim::default_lab_cameras) plus k5 in the north-east corner at 2.5 m,
// looking at the room centre (fills the corner the five leave thinnest).
std::vector<CameraSpec> lab6_cameras();

// The cameras with each one's depth correction (degree-`degree` Chebyshev fit and residual
// covariance K_n) fitted to the simulator's calibration pairs of that sensor
// (sim::calibration_samples, depth::fit_depth_correction).
std::vector<CameraSpec> with_fitted_corrections(std::vector<CameraSpec> cameras, int degree = 8);

// Every shipped rig file by name ("lab5", "lab6", "single", "tum_fr1") and its document.
std::map<std::string, nlohmann::json> shipped_rigs();

}  // namespace rgbdflow::capture
