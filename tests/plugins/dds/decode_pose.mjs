// decode_pose.mjs POSE_CDR TF_STATIC_CDR EXPECTED_JSON: decodes a serialized
// geometry_msgs/msg/PoseWithCovarianceStamped and a tf2_msgs/msg/TFMessage (encapsulation header +
// CDR, as taken from the wire by dds_capture_pose) with an independent ROS 2 decoder,
// @foxglove/rosmsg2-serialization, using the ROS 2 Humble message definitions of
// @foxglove/rosmsg-msgs-common, prints the decoded messages and compares them with EXPECTED_JSON:
// the pose's stamp, frame_id, position, orientation and 36 covariance entries exactly; per
// transform the stamp, frame_id, child_frame_id and translation exactly, the rotation quaternion
// to 1e-15 (the plugin computes it from the rig's matrix, the expected one comes from the
// axis-angle: a few ulp of rounding apart). Exit 0 when all match, 1 otherwise.
import fs from "node:fs";
import { ros2humble } from "@foxglove/rosmsg-msgs-common";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

const [cdrFile, tfFile, expectedFile] = process.argv.slice(2);
if (!cdrFile || !tfFile || !expectedFile) {
  console.error("usage: node decode_pose.mjs POSE_CDR TF_STATIC_CDR EXPECTED_JSON");
  process.exit(1);
}

// The root definition first, then every definition it uses (by their type names).
function definitions(root) {
  const out = [];
  const seen = new Set();
  const visit = (name) => {
    if (seen.has(name)) return;
    seen.add(name);
    const def = ros2humble[name];
    if (!def) throw new Error(`no ROS 2 Humble definition for ${name}`);
    out.push(def);
    for (const field of def.definitions) if (field.isComplex) visit(field.type);
  };
  visit(root);
  return out;
}

const expected = JSON.parse(fs.readFileSync(expectedFile, "utf8"));
const problems = [];
const same = (path, got, want) => {
  if (got !== want) problems.push(`${path}: decoded ${got}, expected ${want}`);
};
const near = (path, got, want, tol) => {
  if (typeof got !== "number" || !(Math.abs(got - want) <= tol))
    problems.push(`${path}: decoded ${got}, expected ${want} (to ${tol})`);
};

// Encapsulation: 00 01 = CDR little endian (XCDR1, plain CDR as ROS 2 Humble writes it).
function decode(file, type) {
  const bytes = fs.readFileSync(file);
  if (bytes[0] !== 0x00 || bytes[1] !== 0x01) {
    console.error(`${file}: encapsulation ${bytes[0]} ${bytes[1]}: not CDR_LE (00 01)`);
    process.exit(1);
  }
  const m = new MessageReader(definitions(type)).readMessage(bytes);
  console.log(JSON.stringify(m, (k, v) => (ArrayBuffer.isView(v) ? Array.from(v) : v)));
  return m;
}

const msg = decode(cdrFile, "geometry_msgs/PoseWithCovarianceStamped");
same("header.stamp.sec", msg.header.stamp.sec, expected.header.stamp.sec);
same("header.stamp.nanosec", msg.header.stamp.nanosec, expected.header.stamp.nanosec);
same("header.frame_id", msg.header.frame_id, expected.header.frame_id);
for (const k of ["x", "y", "z"]) same(`pose.pose.position.${k}`, msg.pose.pose.position[k], expected.pose.pose.position[k]);
for (const k of ["x", "y", "z", "w"])
  same(`pose.pose.orientation.${k}`, msg.pose.pose.orientation[k], expected.pose.pose.orientation[k]);
const cov = Array.from(msg.pose.covariance);
same("pose.covariance.length", cov.length, 36);
for (let i = 0; i < 36; ++i) same(`pose.covariance[${i}]`, cov[i], expected.pose.covariance[i]);

const tf = decode(tfFile, "tf2_msgs/TFMessage");
const want = expected.tf_static.transforms;
same("tf_static.transforms.length", tf.transforms.length, want.length);
for (let i = 0; i < Math.min(tf.transforms.length, want.length); ++i) {
  const g = tf.transforms[i], w = want[i], at = `tf_static.transforms[${i}]`;
  same(`${at}.header.stamp.sec`, g.header.stamp.sec, w.header.stamp.sec);
  same(`${at}.header.stamp.nanosec`, g.header.stamp.nanosec, w.header.stamp.nanosec);
  same(`${at}.header.frame_id`, g.header.frame_id, w.header.frame_id);
  same(`${at}.child_frame_id`, g.child_frame_id, w.child_frame_id);
  for (const k of ["x", "y", "z"])
    same(`${at}.transform.translation.${k}`, g.transform.translation[k], w.transform.translation[k]);
  for (const k of ["x", "y", "z", "w"])
    near(`${at}.transform.rotation.${k}`, g.transform.rotation[k], w.transform.rotation[k], 1e-15);
}

if (problems.length > 0) {
  for (const p of problems) console.error(p);
  process.exit(1);
}
console.log(
  `decode_pose: pose: stamp, frame_id, pose and 36 covariance entries match; tf_static: ${tf.transforms.length} transforms match`,
);
