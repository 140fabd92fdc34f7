#pragma once
// How good a query is, given posterior samples W (S x F): the expected volume removed, minimised
// over every possible answer (paper §IV), or the mutual information between answer and w. Both are
// taken per posterior sample (not on the mean w, the reference's bug). The objective depends on a
// query only through its options' features, so it returns d(value)/d(features); optimisers chain it
// with dΦ/dx.

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "learning/answer_model.hpp"

namespace dempref {

enum class ObjectiveKind {
  // max over queries of min over answers a of E_w[1 − P(a | w)]. With the normalised models
  // (pick_best, ranking) a query of identical options scores 1 − 1/|answers|, the largest possible
  // value, although it teaches nothing; information gain scores it 0.
  kVolumeRemoval,
  kInformationGain,  // I(answer; w) = H(answer) − E_w H(answer | w), over every answer (the tie
                     // too)
};
std::string ToString(ObjectiveKind kind);
ObjectiveKind ObjectiveKindFromString(
    const std::string& text);  // "volume_removal", "information_gain"

// Scratch buffers for one thread's evaluations (no allocation in the hot loop). Sized by the first
// Evaluate of an objective; later calls of the same shape allocate nothing. Samples are processed
// in chunks of a few hundred rows; "rows" below is S when the per-sample terms fit the storage
// budget (they are then kept from the value pass for the gradient pass), else one chunk.
struct ObjectiveWorkspace {
  Eigen::MatrixXd rewards;  // S x n: β w_s·Φ_i
  Eigen::MatrixXd
      d_rewards;  // chunk x n: Σ_a c_a ∂P(a | w_s)/∂r_{s,i}, the per-sample gradient part
  Eigen::MatrixXd gradient_sum;      // n x F: Σ_s d_rewards(s, i) w_s
  Eigen::MatrixXd relative_rewards;  // rows x n: r_i − r_0 (rows padded to whole lane blocks)
  Eigen::MatrixXd exp_rewards;       // rows x n: exp(r_i − r_0)
  Eigen::MatrixXd inverse_sums;      // rows x subsets: 1 / Σ_{i in subset} exp_rewards
  Eigen::MatrixXd log_sums;  // rows x subsets: log Σ_{i in subset} exp_rewards (information gain)
  Eigen::MatrixXd item_weights;              // chunk x n, gradient accumulators
  Eigen::MatrixXd subset_weights;            // chunk x subsets, gradient accumulators
  Eigen::VectorXd answer_probability;        // chunk
  Eigen::VectorXd answer_log_probability;    // chunk
  Eigen::VectorXd mean_probabilities;        // |answers|: (1/S) Σ_s P(a | w_s)
  Eigen::VectorXd log_mean_probabilities;    // |answers|
  Eigen::VectorXd sample_log_sums;           // subsets, one sample (exact path)
  Eigen::VectorXd sample_item_weights;       // n, one sample (exact path)
  Eigen::VectorXd sample_subset_weights;     // subsets, one sample (exact path)
  std::vector<unsigned char> chunk_is_fast;  // per chunk: took the vectorised path
  // One block of kLanes samples in the answer-tree kernels (column = one node, item or subset).
  Eigen::MatrixXd node_probability;      // kLanes x nodes: P(prefix | w_s)
  Eigen::MatrixXd node_log_probability;  // kLanes x nodes
  Eigen::MatrixXd node_weight;           // kLanes x nodes: Σ over the answers below of c_a P(a)
  Eigen::MatrixXd block_item_weights;    // kLanes x n
  Eigen::MatrixXd block_subset_weights;  // kLanes x subsets
  Eigen::MatrixXd answer_lane_sums;      // kLanes x |answers|: Σ_s P(a | w_s) per lane
  Eigen::VectorXd entropy_lane_sums;     // kLanes: Σ_s Σ_a P log P per lane
};

class QueryObjective {
 public:
  // `samples` (S x F) must outlive the objective. Throws std::invalid_argument when the combination
  // is not defined (information gain with kApproxPair(Weak), approx pair with n != 2, n < 2,
  // ranking with n > kMaxRankingOptions), for β < 0, and for null, empty or non-finite samples.
  QueryObjective(ObjectiveKind kind, AnswerModel model, double beta, int num_options,
                 const Eigen::MatrixXd* samples);

  // Value for the options (n x F, one row per option); when `gradient` is not null it gets
  // d(value)/d(options) (n x F). For the volume-removal min, the gradient is that of the minimising
  // answer (the first in answers() on an exact tie). Throws std::invalid_argument for a wrong
  // shape, a non-finite feature, or features so large that β w·Φ could overflow. Thread-safe for
  // distinct workspaces.
  double Evaluate(const Eigen::Ref<const Eigen::MatrixXd>& options, ObjectiveWorkspace& workspace,
                  Eigen::MatrixXd* gradient = nullptr) const;

  int num_options() const { return num_options_; }
  int feature_dim() const;
  ObjectiveKind kind() const { return kind_; }
  AnswerModel model() const { return model_; }
  double beta() const { return beta_; }
  const std::vector<Answer>& answers() const { return answers_; }
  const Eigen::MatrixXd& samples() const { return *samples_; }

  // Chunks where some |β w·(Φ_i − Φ_0)| exceeds this take the slow log-space path (exp(r_i − r_0)
  // would leave the range where sums and products are safe); everything else runs vectorised.
  static constexpr double kSafeSpread = 600.0;
  // Samples per block of the answer-tree kernels (the SIMD lanes; chunks are whole blocks).
  static constexpr int kLanes = 8;
  // Which instruction set runs the objective's kernels: the widest the CPU has by default. All
  // give bit-identical results (no FMA, the same operations in the same order per lane).
  enum class Kernels { kBaseline, kAvx2, kAvx512 };
  static bool Avx2Available();
  static bool Avx512Available();
  // Throws std::invalid_argument for an instruction set the CPU does not have.
  void set_kernels(Kernels kernels);
  Kernels kernels() const { return kernels_; }

  // The answers as a tree of shared prefixes (parents before children): a node is one choice,
  // `item` out of `subset`, after its parent's choices; the leaves are the answers. Rankings of 5
  // options: 205 nodes instead of 120 x 4 steps.
  struct Node {
    int parent;  // −1 at the first choice
    int item;
    int subset;
    int answer;  // index into answers() at a leaf, else −1
  };
  const std::vector<Node>& answer_tree() const { return nodes_; }
  // Which kernel walks the tree: small shapes have one compiled for them (every index a
  // constant, a block's nodes in registers; the same operations in the same order as the general
  // kernel, so bit for bit the same results), the rest the general one.
  enum class TreeKernel {
    kGeneral,
    kTwoChoices,      // rankings and pick-best of 2
    kThreeChoices,    // pick-best of 3, or of 2 with "about the same"
    kRankingOfThree,  // the shipped configs' queries
  };
  TreeKernel tree_kernel() const { return tree_kernel_; }
  // For tests and benchmarks: the general kernel whatever the shape.
  void set_general_tree_kernel();

  // For tests: send every sample through the slow log-space path.
  void set_force_exact(bool force_exact) { force_exact_ = force_exact; }
  // Doubles of per-sample terms a workspace may keep from the value pass for the gradient pass
  // (default 2^23, 64 MiB); beyond it the gradient pass recomputes them chunk by chunk.
  void set_max_stored_doubles(Eigen::Index doubles) { max_stored_doubles_ = doubles; }

 private:
  // An answer is a sequence of choices: at step k the person picks `item` out of the subset
  // `subset` of options still available (index into subsets_). Ranking: n − 1 steps; pick-best: one
  // step.
  struct Step {
    int item;
    int subset;
  };
  // The answer-tree kernels over buffer rows [offset, offset + rows): Σ_s P(a | w_s) (and Σ P log
  // P) per lane, and information gain's d_rewards for those rows.
  void TreeAccumulateChunk(ObjectiveWorkspace& ws, Eigen::Index offset, Eigen::Index rows,
                           bool entropy) const;
  void TreeGradientChunk(ObjectiveWorkspace& ws, Eigen::Index offset, Eigen::Index rows) const;
  // Chunks are rows [begin, begin + rows) of the samples; `offset` is where they sit in the
  // rows-sized buffers (begin when stored, else 0).
  bool ChunkIsSafe(const ObjectiveWorkspace& ws, Eigen::Index begin, Eigen::Index rows) const;
  void PrepareChunk(ObjectiveWorkspace& ws, Eigen::Index begin, Eigen::Index rows,
                    Eigen::Index offset, bool need_logs) const;
  void AccumulateChunkExact(ObjectiveWorkspace& ws, Eigen::Index begin, Eigen::Index rows,
                            double* sum_p_log_p) const;
  // Volume removal's d_rewards: the one minimising answer, step by step.
  void GradientChunk(ObjectiveWorkspace& ws, Eigen::Index offset, Eigen::Index rows,
                     int best_answer) const;
  void GradientChunkExact(ObjectiveWorkspace& ws, Eigen::Index begin, Eigen::Index rows,
                          int best_answer) const;
  // rewards rows [begin, begin + rows) = β samples·optionsᵀ; gradient_sum += d_rewardsᵀ samples.
  void RewardsChunk(const Eigen::Ref<const Eigen::MatrixXd>& options, ObjectiveWorkspace& ws,
                    Eigen::Index begin, Eigen::Index rows) const;
  void AddGradientChunk(ObjectiveWorkspace& ws, Eigen::Index begin, Eigen::Index rows) const;
  // Slow, robust versions for one sample (log-sum-exp per subset).
  void SampleLogSums(ObjectiveWorkspace& ws, Eigen::Index sample) const;
  double SampleLogProbability(const ObjectiveWorkspace& ws, Eigen::Index sample, int answer) const;
  double EvaluateApproxPair(const Eigen::Ref<const Eigen::MatrixXd>& options,
                            ObjectiveWorkspace& ws, Eigen::MatrixXd* gradient) const;

  ObjectiveKind kind_;
  AnswerModel model_;
  double beta_;
  int num_options_;
  // Choices per query: the options, plus the tie pseudo-option for pick_best_weak (its reward is
  // the options' mean reward + log ν, column_bias_'s last entry).
  int num_columns_ = 0;
  Eigen::VectorXd column_bias_;
  const Eigen::MatrixXd* samples_;
  std::vector<Answer> answers_;
  std::vector<unsigned> subsets_;                  // bit masks of options
  std::vector<std::vector<int>> subset_members_;   // options in each subset
  std::vector<std::vector<int>> subsets_of_item_;  // subsets holding each option
  std::vector<Step> steps_;                        // |answers| x steps_per_answer_, answer-major
  std::vector<Node> nodes_;                        // the answer tree, parents first
  int steps_per_answer_ = 0;
  Eigen::Index chunk_rows_ = 0;
  double max_sample_norm_ = 0.0;  // to reject options whose rewards would overflow
  Eigen::Index max_stored_doubles_ = Eigen::Index{1} << 23;
  bool force_exact_ = false;
  Kernels kernels_ = Kernels::kBaseline;
  TreeKernel tree_kernel_ = TreeKernel::kGeneral;
};

}  // namespace dempref
