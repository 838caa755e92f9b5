// fusion.ci: covariance-intersection fusion of the cameras' tracks in the world frame (paper
// sec. VI, eqs. 44-52; docs/algorithms.md §6; CovarianceIntersection).
// Inputs:  estimates TrackEstimate per camera (camera frame; invalid or unconnected: weight 0)
// Outputs: fused     FusedEstimate (world frame; weights per rig camera, summing to 1 over the
//                    cameras used; valid=false when no camera has an estimate)
// Params:  rule      trace_information|improved_fast|optimal|p|pk|pkz, default pkz (the paper's
//                    eq. 52 with the 1/(N-1) normalisation; pkz adds Z_n in m to traces in m^2)
//          covariance split|independent|intersection, default split: the reported P
//                    (fusion_stage.hpp; the fused mean is the same)
//          hold_last bool, default false (fusion_stage.hpp)
// Example: {"id": "fusion", "stage": "fusion.ci", "params": {"rule": "pkz"}}
#include "fusion_stage.hpp"

#include <rgbdflow/plugin.hpp>

namespace rgbdflow::fusion {

class CiStage final : public FusionStage {
 public:
  CiStage() : FusionStage(std::nullopt) {}
  void declare(StageSpec<FusionStageOptions>& s) override {
    s.stage("fusion.ci", "covariance-intersection fusion of the camera tracks (world frame), choice of weight rule");
    FusionStage::declare(s);
    s.choice("rule",
             Choices<WeightRule>{{"trace_information", WeightRule::kTraceInformation},
                                 {"improved_fast", WeightRule::kImprovedFast},
                                 {"optimal", WeightRule::kOptimal},
                                 {"p", WeightRule::kP},
                                 {"pk", WeightRule::kPK},
                                 {"pkz", WeightRule::kPKZ}},
             &FusionStageOptions::rule)
        .describe("CI weight rule (docs/algorithms.md §6)");
  }
};

}  // namespace rgbdflow::fusion

RGBDFLOW_REGISTER_STAGE(rgbdflow::fusion::CiStage);
