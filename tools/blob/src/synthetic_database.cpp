#include "sparsecap/tools/synthetic_database.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace sparsecap::tools {
namespace {

/// splitmix64: a tiny, portable generator with a fully specified output.
class Random {
 public:
  explicit Random(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  /// Uniform in [0, 1).
  double uniform() { return static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0); }
  /// Approximately standard normal: the sum of twelve uniforms minus six (Irwin-Hall).
  double gaussian() {
    double s = 0.0;
    for (int i = 0; i < 12; ++i) s += uniform();
    return s - 6.0;
  }

 private:
  std::uint64_t state_;
};

constexpr double kTwoPi = 6.283185307179586;
constexpr double kDt = 1.0 / 60.0;

/// The fixed parts of the model: the embedding and the activity centres.
struct Model {
  int latent = 0;
  int dim = 0;
  std::vector<double> linear;     // dim x latent
  std::vector<double> quadratic;  // dim x latent, on z_i * z_{i+1}
  std::vector<double> scale;      // latent
};

Model make_model(const SyntheticDatabaseOptions& o, int dim) {
  Model m;
  m.latent = o.latent_dimension;
  m.dim = dim;
  Random rng(o.seed * 0x2545F4914F6CDD1Dull + 17);
  const double inv_sqrt_l = 1.0 / std::sqrt(static_cast<double>(m.latent));
  m.linear.resize(static_cast<std::size_t>(dim * m.latent));
  m.quadratic.resize(m.linear.size());
  for (double& a : m.linear) a = rng.gaussian() * inv_sqrt_l;
  for (double& a : m.quadratic) a = 0.15 * rng.gaussian() * inv_sqrt_l;
  m.scale.resize(static_cast<std::size_t>(m.latent));
  double s = 1.0;
  for (double& v : m.scale) {
    v = s;
    s *= o.spectrum_decay;
  }
  return m;
}

/// One clip of latent motion: per dimension a damped oscillator driven by noise, around a
/// centre, scaled by the spectrum. The activity (frequencies, damping, centre) comes from its
/// own generator, so held-out queries can perform the database's activities with new noise.
/// Writes count x latent values.
void latent_clip(const Model& m, std::uint64_t activity_seed, Random& noise, std::uint32_t count,
                 std::vector<double>& out) {
  const auto l = static_cast<std::size_t>(m.latent);
  Random activity(activity_seed);
  std::vector<double> omega(l), zeta(l), sigma(l), z(l), v(l), centre(l);
  for (std::size_t i = 0; i < l; ++i) {
    omega[i] = kTwoPi * (0.3 + 1.5 * activity.uniform());
    zeta[i] = 0.1 + 0.2 * activity.uniform();
    // Stationary variance of the driven oscillator is sigma^2 / (4 zeta omega^3): make it ~0.5.
    sigma[i] = std::sqrt(0.5 * 4.0 * zeta[i] * omega[i] * omega[i] * omega[i]);
    centre[i] = activity.gaussian();
    z[i] = 0.7 * noise.gaussian();
    v[i] = 0.7 * omega[i] * noise.gaussian();
  }
  const double sqrt_dt = std::sqrt(kDt);
  out.resize(static_cast<std::size_t>(count) * l);
  for (std::uint32_t t = 0; t < count; ++t) {
    for (std::size_t i = 0; i < l; ++i) {
      v[i] +=
          (-omega[i] * omega[i] * z[i] - 2.0 * zeta[i] * omega[i] * v[i]) * kDt + sigma[i] * sqrt_dt * noise.gaussian();
      z[i] += v[i] * kDt;
      out[t * l + i] = m.scale[i] * (centre[i] + z[i]);
    }
  }
}

std::uint64_t activity_seed(const SyntheticDatabaseOptions& o, std::uint32_t activity) {
  return o.seed * 0x9E3779B97F4A7C15ull + 0x632BE59BD9B4E019ull * (activity + 1);
}

/// Number of clips (activities) of the database.
std::uint32_t clip_count(const SyntheticDatabaseOptions& o) {
  const std::uint32_t length = std::max<std::uint32_t>(1, o.clip_length);
  return (o.pose_count + length - 1) / length;
}

/// Raw features of one latent state.
void embed(const Model& m, const SyntheticDatabaseOptions& o, Random& rng, const double* z, float* out) {
  const auto l = static_cast<std::size_t>(m.latent);
  for (int r = 0; r < m.dim; ++r) {
    double f = 0.0;
    const double* a = m.linear.data() + static_cast<std::size_t>(r) * l;
    const double* q = m.quadratic.data() + static_cast<std::size_t>(r) * l;
    for (std::size_t i = 0; i < l; ++i) f += a[i] * z[i] + q[i] * z[i] * z[(i + 1) % l];
    out[r] = static_cast<float>(f + o.noise * rng.gaussian());
  }
  out[0] = 0.0f;  // pelvis x and z in the heading frame
  out[2] = 0.0f;
}

SensorSet make_sensor_set(const SyntheticDatabaseOptions& o) {
  if (o.sensor_count < 1 || o.sensor_count > kMaxSensors) throw std::invalid_argument("synthetic: sensor count");
  if (o.joint_count < o.sensor_count || o.joint_count > kMaxJoints)
    throw std::invalid_argument("synthetic: joint count");
  SensorSet s;
  const char* names[] = {"pelvis", "lhand", "rhand", "lankle", "rankle", "head"};
  for (int i = 0; i < o.sensor_count; ++i) {
    const auto joint = static_cast<JointIndex>(i == 0 ? 0 : (i * (o.joint_count - 1)) / o.sensor_count + 1);
    if (failed(s.add(names[i], joint))) throw std::invalid_argument("synthetic: sensor set");
  }
  return s;
}

Skeleton make_skeleton(const SyntheticDatabaseOptions& o) {
  Skeleton sk;
  for (int j = 0; j < o.joint_count; ++j) {
    char name[32];
    std::snprintf(name, sizeof name, j == 0 ? "hip" : "joint_%02d", j);
    const auto parent = static_cast<JointIndex>(j == 0 ? kNoJoint : (j - 1) / 2);
    const Vec3 offset(j == 0 ? 0.0f : 0.01f * static_cast<float>(j % 5), j == 0 ? 0.0f : 0.1f, 0.0f);
    if (failed(sk.add_joint(name, parent, offset))) throw std::invalid_argument("synthetic: skeleton");
    if (j >= o.joint_count / 2 && failed(sk.set_end_site(static_cast<JointIndex>(j), Vec3(0.0f, 0.05f, 0.0f)))) {
      throw std::invalid_argument("synthetic: end site");
    }
  }
  return sk;
}

Quat unit(double w, double x, double y, double z) {
  const double n = std::sqrt(w * w + x * x + y * y + z * z);
  return Quat(static_cast<float>(w / n), static_cast<float>(x / n), static_cast<float>(y / n),
              static_cast<float>(z / n));
}

/// Raw features (and latent states) of count poses in clips of clip_length poses. Database
/// clips perform activity k for clip k; held-out clips (activities empty) a random one of the
/// database's.
void generate(const Model& m, const SyntheticDatabaseOptions& o, std::uint64_t noise_seed, std::uint32_t count,
              std::uint32_t clip_length, bool held_out, std::vector<float>& raw, std::vector<double>* latent_out,
              std::vector<std::uint32_t>* clip_lengths) {
  Random rng(noise_seed);
  const auto dim = static_cast<std::size_t>(m.dim);
  raw.resize(static_cast<std::size_t>(count) * dim);
  if (latent_out != nullptr) latent_out->resize(static_cast<std::size_t>(count) * static_cast<std::size_t>(m.latent));
  std::vector<double> clip;
  std::uint32_t done = 0;
  const std::uint32_t length = std::max<std::uint32_t>(1, clip_length);
  const std::uint32_t activities = clip_count(o);
  for (std::uint32_t k = 0; done < count; ++k) {
    const std::uint32_t n = std::min(length, count - done);
    if (clip_lengths != nullptr) clip_lengths->push_back(n);
    const std::uint32_t activity = held_out ? static_cast<std::uint32_t>(rng.next() % activities) : k;
    latent_clip(m, activity_seed(o, activity), rng, n, clip);
    for (std::uint32_t t = 0; t < n; ++t) {
      const double* z = clip.data() + static_cast<std::size_t>(t) * static_cast<std::size_t>(m.latent);
      float* f = raw.data() + static_cast<std::size_t>(done + t) * dim;
      if (o.isotropic) {
        for (std::size_t r = 0; r < dim; ++r) f[r] = static_cast<float>(rng.gaussian());
      } else {
        embed(m, o, rng, z, f);
      }
      if (latent_out != nullptr) {
        std::copy(z, z + m.latent,
                  latent_out->data() + static_cast<std::size_t>(done + t) * static_cast<std::size_t>(m.latent));
      }
    }
    done += n;
  }
}

}  // namespace

BlobContents make_synthetic_database(const SyntheticDatabaseOptions& o) {
  if (o.pose_count == 0 || o.latent_dimension < 1) throw std::invalid_argument("synthetic: empty database");
  if (o.animated_joint_count < 1 || o.animated_joint_count > o.joint_count) {
    throw std::invalid_argument("synthetic: animated joint count");
  }
  BlobContents c;
  c.sensor_set = make_sensor_set(o);
  c.skeleton = make_skeleton(o);
  const int dim = c.sensor_set.feature_dimension();
  const auto udim = static_cast<std::size_t>(dim);
  const Model model = make_model(o, dim);

  std::vector<float> raw;
  std::vector<double> latent;
  std::vector<std::uint32_t> clip_lengths;
  generate(model, o, o.seed, o.pose_count, o.clip_length, false, raw, &latent, &clip_lengths);

  // Normalisation from the database's own statistics: unit variance per dimension, then the
  // square root of the term's metric weight, so squared distances weigh terms by c.
  const std::size_t n = o.pose_count;
  const FeatureMoments moments = feature_moments(raw, udim);
  c.normalisation_mean.resize(udim);
  c.normalisation_scale.resize(udim);
  // Term of each dimension in the term-major layout (docs of sensor_features.h).
  std::size_t r = 0;
  for (int t = 0; t < kFeatureTermCount; ++t) {
    const auto term = static_cast<FeatureTerm>(t);
    const float w = c.sensor_set.weights[term];
    if (w <= 0.0f) continue;
    const std::size_t width = static_cast<std::size_t>(feature_term_width(term) * c.sensor_set.count);
    for (std::size_t k = 0; k < width; ++k, ++r) {
      const double sd = std::sqrt(moments.variance[r]);
      c.normalisation_mean[r] = static_cast<float>(moments.mean[r]);
      c.normalisation_scale[r] = static_cast<float>(std::sqrt(static_cast<double>(w)) / (sd > 1e-9 ? sd : 1.0));
    }
  }
  c.standardise_features(raw);

  // Poses driven by the same latent motion.
  const auto joints = static_cast<std::size_t>(o.joint_count);
  const auto l = static_cast<std::size_t>(o.latent_dimension);
  c.root_translations.resize(n);
  c.rotations.resize(n * joints);
  for (std::size_t i = 0; i < n; ++i) {
    const double* z = latent.data() + i * l;
    c.root_translations[i] = Vec3(static_cast<float>(0.3 * z[0]), static_cast<float>(0.95 + 0.03 * z[1 % l]),
                                  static_cast<float>(0.3 * z[2 % l]));
    for (std::size_t j = 0; j < joints; ++j) {
      Quat q = Quat::Identity();
      if (j < static_cast<std::size_t>(o.animated_joint_count)) {
        q = unit(1.0, 0.4 * z[j % l], 0.3 * z[(j + 1) % l], 0.2 * z[(j + 2) % l]);
      } else if (j % 3 == 1) {
        q = unit(0.9, 0.1, 0.0, 0.0);  // a constant, non-identity rotation
      }
      c.rotations[i * joints + j] = q;
    }
  }
  std::uint32_t first = 0;
  for (std::size_t k = 0; k < clip_lengths.size(); ++k) {
    char name[64];
    std::snprintf(name, sizeof name, "synthetic/clip_%04zu", k);
    c.clips.push_back({name, first, clip_lengths[k], 60.0f, 10, 0});
    first += clip_lengths[k];
  }
  if (o.calibration_pose) {
    Pose p = Pose::rest(c.skeleton);
    p.local_translations[0] = Vec3(0.0f, 0.95f, 0.0f);
    p.local_rotations[1] = unit(0.99, 0.0, 0.0, 0.1);
    c.calibration_pose = p;
  }
  SourceHasher hasher;
  const std::string description = "synthetic:" + std::to_string(o.pose_count) + ":" + std::to_string(o.sensor_count) +
                                  ":" + std::to_string(o.latent_dimension) + ":" + std::to_string(o.isotropic) + ":" +
                                  std::to_string(o.seed);
  hasher.add(description, {});
  c.source_hash = hasher.digest();
  return c;
}

std::vector<float> make_synthetic_queries(const SyntheticDatabaseOptions& o, const BlobContents& database,
                                          std::uint32_t count, std::uint64_t seed) {
  const int dim = database.feature_dimension();
  const auto udim = static_cast<std::size_t>(dim);
  const Model model = make_model(o, dim);
  // Each query is the last frame of its own short held-out clip (half a second, so the
  // oscillators have left their random start), performing one of the database's activities.
  constexpr std::uint32_t kFramesPerQuery = 30;
  std::vector<float> raw;
  generate(model, o, seed, count * kFramesPerQuery, kFramesPerQuery, true, raw, nullptr, nullptr);
  std::vector<float> out(static_cast<std::size_t>(count) * udim);
  for (std::size_t i = 0; i < count; ++i) {
    const float* f = raw.data() + (i * kFramesPerQuery + kFramesPerQuery - 1) * udim;
    for (std::size_t k = 0; k < udim; ++k) {
      out[i * udim + k] = (f[k] - database.normalisation_mean[k]) * database.normalisation_scale[k];
    }
  }
  return out;
}

}  // namespace sparsecap::tools
