#include "learning/query_objective.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

// Counts heap allocations while `g_count_allocations` is set (for the no-allocation test).
namespace {
std::atomic<bool> g_count_allocations{false};
std::atomic<long> g_allocations{0};
}  // namespace
// GCC flags malloc/free inside replacement operators as mismatched; they are the replacement.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t size) {
  if (g_count_allocations) ++g_allocations;
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
#pragma GCC diagnostic pop

namespace dempref {
namespace {

struct Case {
  ObjectiveKind kind;
  AnswerModel model;
  int n;
};

std::string Name(const Case& c) {
  return ToString(c.kind) + "/" + ToString(c.model) + "/n=" + std::to_string(c.n);
}

std::vector<Case> AllCases() {
  std::vector<Case> cases;
  for (ObjectiveKind kind : {ObjectiveKind::kVolumeRemoval, ObjectiveKind::kInformationGain}) {
    for (AnswerModel model :
         {AnswerModel::kPickBest, AnswerModel::kRanking, AnswerModel::kPickBestWeak}) {
      for (int n = 2; n <= 4; ++n) cases.push_back({kind, model, n});
    }
  }
  cases.push_back({ObjectiveKind::kVolumeRemoval, AnswerModel::kApproxPair, 2});
  cases.push_back({ObjectiveKind::kVolumeRemoval, AnswerModel::kApproxPairWeak, 2});
  return cases;
}

// Posterior-like samples: unit directions around `center` with some spread (S x F).
Eigen::MatrixXd Samples(int count, int dim, double spread, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal;
  Eigen::VectorXd center(dim);
  for (int j = 0; j < dim; ++j) center[j] = normal(rng);
  center.normalize();
  Eigen::MatrixXd samples(count, dim);
  for (int s = 0; s < count; ++s) {
    for (int j = 0; j < dim; ++j) samples(s, j) = center[j] + spread * normal(rng);
    samples.row(s).normalize();
  }
  return samples;
}

Eigen::MatrixXd Options(int n, int dim, double scale, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uniform(-scale, scale);
  Eigen::MatrixXd options(n, dim);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < dim; ++j) options(i, j) = uniform(rng);
  }
  return options;
}

// Mean over samples of P(a | w_s) for every answer, from the answer model itself.
Eigen::VectorXd BruteMeanProbabilities(const Case& c, double beta, const Eigen::MatrixXd& samples,
                                       const Eigen::MatrixXd& options, double* mean_entropy) {
  const size_t num_answers = AllAnswers(c.model, c.n).size();
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(num_answers);
  double entropy = 0.0;
  for (Eigen::Index s = 0; s < samples.rows(); ++s) {
    const Eigen::VectorXd rewards = options * samples.row(s).transpose();
    const Eigen::VectorXd p = AnswerProbabilities(c.model, beta, rewards);
    mean += p;
    for (Eigen::Index a = 0; a < p.size(); ++a) entropy -= p[a] > 0.0 ? p[a] * std::log(p[a]) : 0.0;
  }
  *mean_entropy = entropy / samples.rows();
  return mean / samples.rows();
}

double BruteValue(const Case& c, double beta, const Eigen::MatrixXd& samples,
                  const Eigen::MatrixXd& options) {
  double mean_entropy = 0.0;
  const Eigen::VectorXd mean = BruteMeanProbabilities(c, beta, samples, options, &mean_entropy);
  if (c.kind == ObjectiveKind::kVolumeRemoval) return 1.0 - mean.maxCoeff();
  double entropy = 0.0;
  for (Eigen::Index a = 0; a < mean.size(); ++a)
    entropy -= mean[a] > 0.0 ? mean[a] * std::log(mean[a]) : 0.0;
  return entropy - mean_entropy;
}

// For volume removal, how far the minimising answer is from the runner-up (ties make the min
// kinked).
double VolumeMargin(const Case& c, double beta, const Eigen::MatrixXd& samples,
                    const Eigen::MatrixXd& options) {
  double unused = 0.0;
  Eigen::VectorXd mean = BruteMeanProbabilities(c, beta, samples, options, &unused);
  std::sort(mean.data(), mean.data() + mean.size());
  return mean[mean.size() - 1] - mean[mean.size() - 2];
}

TEST(QueryObjectiveTest, KindNamesRoundTrip) {
  for (ObjectiveKind kind : {ObjectiveKind::kVolumeRemoval, ObjectiveKind::kInformationGain}) {
    EXPECT_EQ(ObjectiveKindFromString(ToString(kind)), kind);
  }
  EXPECT_THROW(ObjectiveKindFromString("entropy"), std::invalid_argument);
}

TEST(QueryObjectiveTest, ValueMatchesBruteForceOverSamples) {
  const Eigen::MatrixXd samples = Samples(700, 3, 0.6, 1);  // > one chunk of rows
  std::mt19937_64 rng(2);
  for (const Case& c : AllCases()) {
    const QueryObjective objective(c.kind, c.model, 5.0, c.n, &samples);
    ObjectiveWorkspace workspace;
    for (int trial = 0; trial < 3; ++trial) {
      const Eigen::MatrixXd options = Options(c.n, 3, 1.0, rng);
      const double expected = BruteValue(c, 5.0, samples, options);
      EXPECT_NEAR(objective.Evaluate(options, workspace), expected, 1e-12) << Name(c);
      Eigen::MatrixXd gradient;
      EXPECT_NEAR(objective.Evaluate(options, workspace, &gradient), expected, 1e-12) << Name(c);
    }
  }
}

TEST(QueryObjectiveTest, GradientMatchesFiniteDifferences) {
  const Eigen::MatrixXd samples = Samples(600, 4, 0.5, 3);
  std::mt19937_64 rng(4);
  const double h = 1e-6;
  for (const Case& c : AllCases()) {
    const QueryObjective objective(c.kind, c.model, 5.0, c.n, &samples);
    ObjectiveWorkspace workspace;
    for (int trial = 0; trial < 2; ++trial) {
      Eigen::MatrixXd options = Options(c.n, 4, 0.7, rng);
      // Away from ties of the min (where volume removal has no derivative).
      while (c.kind == ObjectiveKind::kVolumeRemoval &&
             VolumeMargin(c, 5.0, samples, options) < 1e-3) {
        options = Options(c.n, 4, 0.7, rng);
      }
      Eigen::MatrixXd gradient;
      objective.Evaluate(options, workspace, &gradient);
      ASSERT_EQ(gradient.rows(), c.n);
      ASSERT_EQ(gradient.cols(), 4);
      for (int i = 0; i < c.n; ++i) {
        for (int j = 0; j < 4; ++j) {
          Eigen::MatrixXd plus = options, minus = options;
          plus(i, j) += h;
          minus(i, j) -= h;
          const double numeric =
              (objective.Evaluate(plus, workspace) - objective.Evaluate(minus, workspace)) /
              (2.0 * h);
          EXPECT_NEAR(gradient(i, j), numeric, 1e-7 + 1e-5 * std::abs(numeric))
              << Name(c) << " d/dPhi(" << i << "," << j << ")";
        }
      }
    }
  }
}

TEST(QueryObjectiveTest, InvariantToTheOrderOfOptions) {
  const Eigen::MatrixXd samples = Samples(500, 3, 0.7, 5);
  std::mt19937_64 rng(6);
  for (const Case& c : AllCases()) {
    const QueryObjective objective(c.kind, c.model, 5.0, c.n, &samples);
    ObjectiveWorkspace workspace;
    const Eigen::MatrixXd options = Options(c.n, 3, 1.0, rng);
    Eigen::MatrixXd gradient;
    const double value = objective.Evaluate(options, workspace, &gradient);
    std::vector<int> order(c.n);
    std::iota(order.begin(), order.end(), 0);
    while (std::next_permutation(order.begin(), order.end())) {
      Eigen::MatrixXd permuted(c.n, 3);
      for (int k = 0; k < c.n; ++k) permuted.row(k) = options.row(order[k]);
      Eigen::MatrixXd permuted_gradient;
      EXPECT_NEAR(objective.Evaluate(permuted, workspace, &permuted_gradient), value, 1e-12)
          << Name(c);
      for (int k = 0; k < c.n; ++k) {
        EXPECT_LT((permuted_gradient.row(k) - gradient.row(order[k])).cwiseAbs().maxCoeff(), 1e-10)
            << Name(c) << " row " << k;
      }
    }
  }
}

TEST(QueryObjectiveTest, IdenticalOptionsTeachNothing) {
  const Eigen::MatrixXd samples = Samples(300, 3, 0.8, 7);
  const Eigen::RowVector3d phi(0.4, -1.0, 2.0);
  for (const Case& c : AllCases()) {
    const QueryObjective objective(c.kind, c.model, 5.0, c.n, &samples);
    ObjectiveWorkspace workspace;
    const Eigen::MatrixXd options = phi.replicate(c.n, 1);
    const double value = objective.Evaluate(options, workspace);
    if (c.kind == ObjectiveKind::kInformationGain ||
        StrictModel(c.model) == AnswerModel::kApproxPair) {
      EXPECT_NEAR(value, 0.0, 1e-12) << Name(c);
    } else {
      // With a normalised model every answer has probability 1/|answers| for every w, so the
      // "removed volume" 1 − 1/|answers| is the largest any query can reach: volume removal with
      // exact softmax / Plackett–Luce does not penalise uninformative queries (information gain
      // does).
      const double uniform = 1.0 - 1.0 / objective.answers().size();
      EXPECT_NEAR(value, uniform, 1e-12) << Name(c);
      std::mt19937_64 rng(8);
      for (int trial = 0; trial < 5; ++trial) {
        EXPECT_LE(objective.Evaluate(Options(c.n, 3, 1.0, rng), workspace), uniform + 1e-12);
      }
    }
  }
}

TEST(QueryObjectiveTest, ExactPathAgreesWithVectorisedPath) {
  const Eigen::MatrixXd samples = Samples(1100, 3, 0.6, 9);
  std::mt19937_64 rng(10);
  for (const Case& c : AllCases()) {
    QueryObjective fast(c.kind, c.model, 5.0, c.n, &samples);
    QueryObjective exact(c.kind, c.model, 5.0, c.n, &samples);
    exact.set_force_exact(true);
    ObjectiveWorkspace workspace;
    const Eigen::MatrixXd options = Options(c.n, 3, 1.0, rng);
    Eigen::MatrixXd fast_gradient, exact_gradient;
    EXPECT_NEAR(fast.Evaluate(options, workspace, &fast_gradient),
                exact.Evaluate(options, workspace, &exact_gradient), 1e-13)
        << Name(c);
    EXPECT_LT((fast_gradient - exact_gradient).cwiseAbs().maxCoeff(),
              1e-12 * std::max(1.0, exact_gradient.cwiseAbs().maxCoeff()))
        << Name(c);
  }
}

TEST(QueryObjectiveTest, RecomputingInTheGradientPassGivesTheSameResult) {
  const Eigen::MatrixXd samples = Samples(1100, 3, 0.6, 19);
  std::mt19937_64 rng(20);
  for (const Case& c : AllCases()) {
    QueryObjective stored(c.kind, c.model, 5.0, c.n, &samples);
    QueryObjective recomputed(c.kind, c.model, 5.0, c.n, &samples);
    recomputed.set_max_stored_doubles(0);
    ObjectiveWorkspace workspace;
    const Eigen::MatrixXd options = Options(c.n, 3, 1.0, rng);
    Eigen::MatrixXd stored_gradient, recomputed_gradient;
    EXPECT_NEAR(stored.Evaluate(options, workspace, &stored_gradient),
                recomputed.Evaluate(options, workspace, &recomputed_gradient), 1e-15)
        << Name(c);
    EXPECT_LT((stored_gradient - recomputed_gradient).cwiseAbs().maxCoeff(), 1e-15) << Name(c);
  }
}

TEST(QueryObjectiveTest, HugeRewardDifferencesStayFiniteAndCorrect) {
  // β·|Φ_i − Φ_0|·|w| up to ~2000: most chunks leave the vectorised range.
  // The first 600 samples are short, so their rewards stay small: the first chunk runs vectorised,
  // the others take the exact path.
  Eigen::MatrixXd samples = Samples(1200, 2, 1.0, 11);
  samples.topRows(600) *= 1e-3;
  std::mt19937_64 rng(12);
  for (const Case& c : AllCases()) {
    const QueryObjective objective(c.kind, c.model, 5.0, c.n, &samples);
    ObjectiveWorkspace workspace;
    const Eigen::MatrixXd options = Options(c.n, 2, 200.0, rng);
    Eigen::MatrixXd gradient;
    const double value = objective.Evaluate(options, workspace, &gradient);
    EXPECT_NEAR(value, BruteValue(c, 5.0, samples, options), 1e-12) << Name(c);
    EXPECT_TRUE(gradient.allFinite()) << Name(c);
  }
}

TEST(QueryObjectiveTest, WorkspaceServesObjectivesOfOtherShapes) {
  const Eigen::MatrixXd big = Samples(900, 3, 0.5, 13);
  const Eigen::MatrixXd small = Samples(100, 3, 0.5, 14);
  const QueryObjective a(ObjectiveKind::kInformationGain, AnswerModel::kRanking, 5.0, 3, &big);
  const QueryObjective b(ObjectiveKind::kVolumeRemoval, AnswerModel::kPickBest, 5.0, 2, &small);
  std::mt19937_64 rng(15);
  const Eigen::MatrixXd options_a = Options(3, 3, 1.0, rng);
  const Eigen::MatrixXd options_b = Options(2, 3, 1.0, rng);
  ObjectiveWorkspace shared, fresh_a, fresh_b;
  Eigen::MatrixXd g_shared, g_fresh;
  for (int round = 0; round < 2; ++round) {
    EXPECT_EQ(a.Evaluate(options_a, shared, &g_shared), a.Evaluate(options_a, fresh_a, &g_fresh));
    EXPECT_TRUE(g_shared == g_fresh);
    EXPECT_EQ(b.Evaluate(options_b, shared, &g_shared), b.Evaluate(options_b, fresh_b, &g_fresh));
    EXPECT_TRUE(g_shared == g_fresh);
  }
}

TEST(QueryObjectiveTest, RepeatedEvaluationsDoNotAllocate) {
  const Eigen::MatrixXd samples = Samples(5000, 4, 0.5, 16);
  std::mt19937_64 rng(17);
  for (const Case& c : AllCases()) {
    const QueryObjective objective(c.kind, c.model, 5.0, c.n, &samples);
    ObjectiveWorkspace workspace;
    const Eigen::MatrixXd options = Options(c.n, 4, 1.0, rng);
    Eigen::MatrixXd gradient;
    objective.Evaluate(options, workspace, &gradient);  // sizes the buffers
    objective.Evaluate(options, workspace);
    g_allocations = 0;
    g_count_allocations = true;
    objective.Evaluate(options, workspace, &gradient);
    objective.Evaluate(options, workspace);
    g_count_allocations = false;
    EXPECT_EQ(g_allocations.load(), 0) << Name(c);
  }
}

TEST(QueryObjectiveTest, RejectsWhatIsNotDefined) {
  const Eigen::MatrixXd samples = Samples(10, 3, 0.5, 18);
  EXPECT_THROW(
      QueryObjective(ObjectiveKind::kInformationGain, AnswerModel::kApproxPair, 5.0, 2, &samples),
      std::invalid_argument);
  EXPECT_THROW(QueryObjective(ObjectiveKind::kInformationGain, AnswerModel::kApproxPairWeak, 5.0, 2,
                              &samples),
               std::invalid_argument);
  EXPECT_THROW(
      QueryObjective(ObjectiveKind::kVolumeRemoval, AnswerModel::kApproxPairWeak, 5.0, 3, &samples),
      std::invalid_argument);
  EXPECT_THROW(
      QueryObjective(ObjectiveKind::kVolumeRemoval, AnswerModel::kApproxPair, 5.0, 3, &samples),
      std::invalid_argument);
  EXPECT_THROW(
      QueryObjective(ObjectiveKind::kVolumeRemoval, AnswerModel::kRanking, 5.0, 1, &samples),
      std::invalid_argument);
  EXPECT_THROW(
      QueryObjective(ObjectiveKind::kVolumeRemoval, AnswerModel::kRanking, 5.0, 3, nullptr),
      std::invalid_argument);
  EXPECT_THROW(
      QueryObjective(ObjectiveKind::kVolumeRemoval, AnswerModel::kRanking, -1.0, 3, &samples),
      std::invalid_argument);
  const QueryObjective objective(ObjectiveKind::kVolumeRemoval, AnswerModel::kRanking, 5.0, 3,
                                 &samples);
  EXPECT_EQ(objective.feature_dim(), 3);
  EXPECT_EQ(objective.answers().size(), 6u);
  ObjectiveWorkspace workspace;
  try {
    objective.Evaluate(Eigen::MatrixXd::Zero(2, 3), workspace);
    FAIL() << "wrong option count accepted";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("2 x 3"), std::string::npos) << error.what();
  }
  EXPECT_THROW(objective.Evaluate(Eigen::MatrixXd::Zero(3, 4), workspace), std::invalid_argument);
  Eigen::MatrixXd bad = Eigen::MatrixXd::Zero(3, 3);
  bad(0, 0) = NAN;
  EXPECT_THROW(objective.Evaluate(bad, workspace), std::invalid_argument);
  EXPECT_THROW(objective.Evaluate(Eigen::MatrixXd::Constant(3, 3, 1e305), workspace),
               std::invalid_argument);
}

// A plain reference for the value and gradient: per sample, every answer's probability from the
// answer model and its derivative d log P(a)/d r from the choice structure written out per model
// (no answer tree, no chunks, no SIMD).
struct Reference {
  double value = 0.0;
  Eigen::MatrixXd gradient;
  double margin = 1.0;  // volume removal: best minus runner-up mean probability
};

// d log P(answer | rewards)/d rewards (size n) for the normalised models.
Eigen::VectorXd ReferenceLogGradient(AnswerModel model, double beta, const Eigen::VectorXd& rewards,
                                     const Answer& answer) {
  const int n = static_cast<int>(rewards.size());
  Eigen::VectorXd d = Eigen::VectorXd::Zero(n);
  auto softmax = [&](const std::vector<int>& members, const std::vector<double>& r) {
    double top = -1e300;
    for (int i : members) top = std::max(top, r[i]);
    double sum = 0.0;
    for (int i : members) sum += std::exp(r[i] - top);
    std::vector<double> p(r.size(), 0.0);
    for (int i : members) p[i] = std::exp(r[i] - top) / sum;
    return p;
  };
  if (model == AnswerModel::kPickBestWeak) {
    // Choices: the n options and the tie, whose reward is the mean reward + log ν.
    std::vector<double> r(n + 1);
    for (int i = 0; i < n; ++i) r[i] = beta * rewards[i];
    r[n] = beta * rewards.mean() + std::log(kAboutTheSameWeight);
    std::vector<int> all(n + 1);
    std::iota(all.begin(), all.end(), 0);
    const std::vector<double> p = softmax(all, r);
    const int chosen = answer[0] == kAboutTheSame ? n : answer[0];
    std::vector<double> d_column(n + 1);
    for (int c = 0; c <= n; ++c) d_column[c] = (c == chosen ? 1.0 : 0.0) - p[c];
    for (int i = 0; i < n; ++i) d[i] = beta * (d_column[i] + d_column[n] / n);
    return d;
  }
  std::vector<double> r(n);
  for (int i = 0; i < n; ++i) r[i] = beta * rewards[i];
  std::vector<int> remaining(n);
  std::iota(remaining.begin(), remaining.end(), 0);
  const int steps = model == AnswerModel::kRanking ? n - 1 : 1;
  for (int k = 0; k < steps; ++k) {
    const std::vector<double> p = softmax(remaining, r);
    for (int i : remaining) d[i] += beta * ((i == answer[k] ? 1.0 : 0.0) - p[i]);
    remaining.erase(std::find(remaining.begin(), remaining.end(), answer[k]));
  }
  return d;
}

Reference ReferenceObjective(const Case& c, double beta, const Eigen::MatrixXd& samples,
                             const Eigen::MatrixXd& options) {
  const std::vector<Answer> answers = AllAnswers(c.model, c.n);
  const Eigen::Index count = samples.rows();
  const Eigen::Index num_answers = static_cast<Eigen::Index>(answers.size());
  Eigen::MatrixXd p(count, num_answers);
  for (Eigen::Index s = 0; s < count; ++s) {
    const Eigen::VectorXd rewards = options * samples.row(s).transpose();
    p.row(s) = AnswerProbabilities(c.model, beta, rewards).transpose();
  }
  const Eigen::VectorXd mean = p.colwise().mean().transpose();
  Reference result;
  result.gradient = Eigen::MatrixXd::Zero(c.n, samples.cols());
  const bool approx = StrictModel(c.model) == AnswerModel::kApproxPair;
  const Eigen::Index answers_counted = approx ? 2 : num_answers;  // approx: the tie never wins
  if (c.kind == ObjectiveKind::kVolumeRemoval) {
    Eigen::Index best = 0;
    for (Eigen::Index a = 1; a < answers_counted; ++a) {
      if (mean[a] > mean[best]) best = a;
    }
    std::vector<double> sorted(mean.data(), mean.data() + answers_counted);
    std::sort(sorted.begin(), sorted.end());
    result.margin = sorted[sorted.size() - 1] - sorted[sorted.size() - 2];
    result.value = 1.0 - mean[best];
    for (Eigen::Index s = 0; s < count; ++s) {
      const Eigen::VectorXd rewards = options * samples.row(s).transpose();
      Eigen::VectorXd d_p(c.n);
      if (approx) {
        // P(best) = min(1, exp(β(r_best − r_other))): flat where it is 1.
        const int other = 1 - static_cast<int>(best);
        const double q = p(s, best);
        const double slope = q < 1.0 ? beta * q : 0.0;
        d_p[best] = slope;
        d_p[other] = -slope;
      } else {
        d_p = p(s, best) * ReferenceLogGradient(c.model, beta, rewards, answers[best]);
      }
      result.gradient -= d_p * samples.row(s) / static_cast<double>(count);
    }
    return result;
  }
  double entropy = 0.0, mean_entropy = 0.0;
  for (Eigen::Index a = 0; a < num_answers; ++a) entropy -= mean[a] * std::log(mean[a]);
  for (Eigen::Index s = 0; s < count; ++s) {
    const Eigen::VectorXd rewards = options * samples.row(s).transpose();
    Eigen::VectorXd d(c.n);
    d.setZero();
    for (Eigen::Index a = 0; a < num_answers; ++a) {
      const double log_p = std::log(p(s, a));
      mean_entropy -= p(s, a) * log_p;
      d += (log_p - std::log(mean[a])) * p(s, a) *
           ReferenceLogGradient(c.model, beta, rewards, answers[a]);
    }
    result.gradient += d * samples.row(s) / static_cast<double>(count);
  }
  result.value = entropy - mean_entropy / static_cast<double>(count);
  return result;
}

std::vector<Case> CasesUpToFive() {
  std::vector<Case> cases;
  for (ObjectiveKind kind : {ObjectiveKind::kVolumeRemoval, ObjectiveKind::kInformationGain}) {
    for (AnswerModel model :
         {AnswerModel::kPickBest, AnswerModel::kRanking, AnswerModel::kPickBestWeak}) {
      for (int n = 2; n <= 5; ++n) cases.push_back({kind, model, n});
    }
  }
  cases.push_back({ObjectiveKind::kVolumeRemoval, AnswerModel::kApproxPair, 2});
  cases.push_back({ObjectiveKind::kVolumeRemoval, AnswerModel::kApproxPairWeak, 2});
  return cases;
}

// The objective against the plain reference over many random queries: every kind and answer
// model, up to 5 options (120 rankings), options of small to large spread, 700 samples (a chunk
// and a tail that is not whole 8-sample blocks). Tolerance: 1e-12 on the value, 1e-10 relative to
// the largest entry on the gradient.
TEST(QueryObjectiveTest, MatchesAPlainReferenceOverManyRandomQueries) {
  const Eigen::MatrixXd samples = Samples(700, 4, 0.6, 21);
  std::mt19937_64 rng(22);
  std::uniform_real_distribution<double> scale(0.1, 2.0);
  for (const Case& c : CasesUpToFive()) {
    const QueryObjective objective(c.kind, c.model, 5.0, c.n, &samples);
    ObjectiveWorkspace workspace;
    int compared = 0;
    for (int trial = 0; compared < 8; ++trial) {
      ASSERT_LT(trial, 100) << Name(c) << ": too many near-ties";
      const Eigen::MatrixXd options = Options(c.n, 4, scale(rng), rng);
      const Reference expected = ReferenceObjective(c, 5.0, samples, options);
      // Volume removal has no derivative where two answers tie for the min.
      if (c.kind == ObjectiveKind::kVolumeRemoval && expected.margin < 1e-9) continue;
      ++compared;
      Eigen::MatrixXd gradient;
      const double value = objective.Evaluate(options, workspace, &gradient);
      EXPECT_NEAR(value, expected.value, 1e-12) << Name(c);
      EXPECT_NEAR(objective.Evaluate(options, workspace), expected.value, 1e-12) << Name(c);
      const double size = std::max(1.0, expected.gradient.cwiseAbs().maxCoeff());
      EXPECT_LT((gradient - expected.gradient).cwiseAbs().maxCoeff(), 1e-10 * size)
          << Name(c) << "\n"
          << gradient << "\nexpected\n"
          << expected.gradient;
    }
  }
}

// The answer tree: rankings of n options share prefixes (n + n(n−1) + ... + n!/1 nodes), pick-best
// answers are one node each, and the path from each leaf up spells its answer.
TEST(QueryObjectiveTest, AnswerTreeSharesPrefixesAndSpellsEveryAnswer) {
  const Eigen::MatrixXd samples = Samples(10, 3, 0.5, 23);
  const QueryObjective ranking(ObjectiveKind::kInformationGain, AnswerModel::kRanking, 5.0, 5,
                               &samples);
  EXPECT_EQ(ranking.answer_tree().size(), 5u + 20u + 60u + 120u);
  const QueryObjective weak(ObjectiveKind::kInformationGain, AnswerModel::kPickBestWeak, 5.0, 4,
                            &samples);
  EXPECT_EQ(weak.answer_tree().size(), 5u);
  for (const QueryObjective* objective : {&ranking, &weak}) {
    const std::vector<QueryObjective::Node>& tree = objective->answer_tree();
    std::vector<int> leaves_of_answer(objective->answers().size(), 0);
    for (size_t v = 0; v < tree.size(); ++v) {
      EXPECT_LT(tree[v].parent, static_cast<int>(v)) << "parents come first";
      if (tree[v].answer < 0) continue;
      ++leaves_of_answer[tree[v].answer];
      std::vector<int> items;
      for (int at = static_cast<int>(v); at >= 0; at = tree[at].parent)
        items.insert(items.begin(), tree[at].item);
      Answer answer = objective->answers()[tree[v].answer];
      if (objective->model() == AnswerModel::kRanking) answer.pop_back();    // the last is forced
      if (answer[0] == kAboutTheSame) answer[0] = objective->num_options();  // the tie column
      EXPECT_EQ(items, answer);
    }
    for (int count : leaves_of_answer) EXPECT_EQ(count, 1);
  }
}

// The instruction sets this CPU can run, the baseline (SSE2) first.
std::vector<QueryObjective::Kernels> AvailableKernels() {
  std::vector<QueryObjective::Kernels> kernels = {QueryObjective::Kernels::kBaseline};
  if (QueryObjective::Avx2Available()) kernels.push_back(QueryObjective::Kernels::kAvx2);
  if (QueryObjective::Avx512Available()) kernels.push_back(QueryObjective::Kernels::kAvx512);
  return kernels;
}

// The AVX2 and AVX-512 kernels compute exactly what the baseline (SSE2) kernels compute: no FMA,
// the same operations per lane, lane sums in a fixed order. The widest is the default; asking
// for one the CPU does not have fails.
TEST(QueryObjectiveTest, EveryInstructionSetGivesBitIdenticalResults) {
  const Eigen::MatrixXd samples = Samples(1100, 4, 0.6, 24);
  const std::vector<QueryObjective::Kernels> kernels = AvailableKernels();
  {
    QueryObjective objective(ObjectiveKind::kInformationGain, AnswerModel::kRanking, 5.0, 3,
                             &samples);
    EXPECT_EQ(objective.kernels(), kernels.back()) << "the widest is the default";
    if (!QueryObjective::Avx2Available()) {
      EXPECT_THROW(objective.set_kernels(QueryObjective::Kernels::kAvx2), std::invalid_argument);
    }
    if (!QueryObjective::Avx512Available()) {
      EXPECT_THROW(objective.set_kernels(QueryObjective::Kernels::kAvx512), std::invalid_argument);
    }
  }
  if (kernels.size() == 1) GTEST_SKIP() << "this CPU has only the baseline kernels";
  std::mt19937_64 rng(25);
  for (const Case& c : CasesUpToFive()) {
    QueryObjective baseline(c.kind, c.model, 5.0, c.n, &samples);
    baseline.set_kernels(QueryObjective::Kernels::kBaseline);
    for (size_t k = 1; k < kernels.size(); ++k) {
      QueryObjective wide(c.kind, c.model, 5.0, c.n, &samples);
      wide.set_kernels(kernels[k]);
      ObjectiveWorkspace workspace;
      for (int trial = 0; trial < 3; ++trial) {
        const Eigen::MatrixXd options = Options(c.n, 4, 1.5, rng);
        Eigen::MatrixXd wide_gradient, baseline_gradient;
        EXPECT_EQ(wide.Evaluate(options, workspace, &wide_gradient),
                  baseline.Evaluate(options, workspace, &baseline_gradient))
            << Name(c) << " kernels " << k;
        EXPECT_TRUE(wide_gradient == baseline_gradient) << Name(c) << " kernels " << k;
        EXPECT_EQ(wide.Evaluate(options, workspace), baseline.Evaluate(options, workspace))
            << Name(c) << " kernels " << k;
      }
    }
  }
}

// The small shapes have tree kernels compiled for them; each computes exactly what the general
// kernel computes (the same operations in the same order), with either instruction set, on
// samples that end in a partial block, whether the value pass's terms are kept or recomputed.
TEST(QueryObjectiveTest, CompiledTreeKernelsGiveBitIdenticalResults) {
  using TreeKernel = QueryObjective::TreeKernel;
  const Eigen::MatrixXd samples = Samples(1100, 4, 0.6, 26);
  std::mt19937_64 rng(27);
  int compiled_cases = 0;
  for (const Case& c : CasesUpToFive()) {
    const QueryObjective probe(c.kind, c.model, 5.0, c.n, &samples);
    TreeKernel expected = TreeKernel::kGeneral;
    const bool pick_best = c.model == AnswerModel::kPickBest;
    const bool weak = c.model == AnswerModel::kPickBestWeak;
    if ((c.model == AnswerModel::kRanking || pick_best) && c.n == 2) {
      expected = TreeKernel::kTwoChoices;
    } else if ((pick_best && c.n == 3) || (weak && c.n == 2)) {
      expected = TreeKernel::kThreeChoices;
    } else if (c.model == AnswerModel::kRanking && c.n == 3) {
      expected = TreeKernel::kRankingOfThree;
    }
    ASSERT_EQ(probe.tree_kernel(), expected) << Name(c);
    if (expected == TreeKernel::kGeneral) continue;
    ++compiled_cases;
    for (QueryObjective::Kernels kernels : AvailableKernels()) {
      for (bool keep_terms : {true, false}) {
        QueryObjective compiled(c.kind, c.model, 5.0, c.n, &samples);
        QueryObjective general(c.kind, c.model, 5.0, c.n, &samples);
        general.set_general_tree_kernel();
        ASSERT_EQ(general.tree_kernel(), TreeKernel::kGeneral);
        for (QueryObjective* objective : {&compiled, &general}) {
          objective->set_kernels(kernels);
          if (!keep_terms) objective->set_max_stored_doubles(0);
        }
        ObjectiveWorkspace workspace;
        for (int trial = 0; trial < 3; ++trial) {
          const Eigen::MatrixXd options = Options(c.n, 4, 1.5, rng);
          Eigen::MatrixXd compiled_gradient, general_gradient;
          EXPECT_EQ(compiled.Evaluate(options, workspace, &compiled_gradient),
                    general.Evaluate(options, workspace, &general_gradient))
              << Name(c);
          EXPECT_TRUE(compiled_gradient == general_gradient) << Name(c);
          EXPECT_EQ(compiled.Evaluate(options, workspace), general.Evaluate(options, workspace))
              << Name(c);
        }
      }
    }
  }
  EXPECT_EQ(compiled_cases, 10);  // 2 kinds x (ranking 2, 3; pick-best 2, 3; weak pick-best 2)
}

}  // namespace
}  // namespace dempref
