// Codec speed and quality: VQ training and encoding at 2SP sizes (D = 48, up to
// 65,536 entries, a million vectors), and image coding bytes for smooth vs noisy
// images. Run: codec_bench --benchmark_format=json (counters carry the figures).
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>

#include "common/codec/image_codec.h"
#include "common/codec/vq.h"
#include "tests/codec/vq_blocks.h"

namespace lf::codec {
namespace {

const std::vector<float>& Data() {
  static const std::vector<float> v = Blocks(1 << 20, 11);
  return v;
}

void BM_VqTrain(benchmark::State& state) {
  VqOptions o;
  o.codebook_size = static_cast<uint32_t>(state.range(0));
  o.threads = static_cast<int>(state.range(1));
  o.max_training_vectors = static_cast<uint64_t>(state.range(2));
  double mse = 0;
  for (auto _ : state) {
    auto cb = TrainVq(Data(), 48, o);
    mse = cb->train_mse();
    benchmark::DoNotOptimize(cb);
  }
  state.counters["train_mse"] = mse;
  state.counters["train_psnr_db"] = 10 * std::log10(1.0 / mse);
}
BENCHMARK(BM_VqTrain)
    ->Args({4096, 2, 1 << 18})
    ->Args({65536, 2, 1 << 18})
    ->Args({65536, 2, 1 << 20})
    ->Args({65536, 1, 1 << 18})
    ->Unit(benchmark::kSecond)
    ->Iterations(1);

// Encoding all 2^20 vectors; refine = leaves searched around the tree's leaf.
void BM_VqEncode(benchmark::State& state) {
  static StatusOr<VqCodebook> cb = [] {
    VqOptions o;
    o.codebook_size = 65536;
    o.threads = 2;
    return TrainVq(Data(), 48, o);
  }();
  cb->set_refine_leaves(static_cast<uint32_t>(state.range(0)));
  std::vector<uint16_t> codes(Data().size() / 48);
  for (auto _ : state) benchmark::DoNotOptimize(cb->EncodeAll(Data(), codes, 2));
  state.SetItemsProcessed(state.iterations() * codes.size());
  // Quality on vectors outside the training sample, and against exhaustive search.
  static const std::vector<float> test = Blocks(2000, 99);
  double e = 0, ex = 0;
  for (size_t i = 0; i < 2000; ++i) {
    auto a = cb->entry(cb->Encode(&test[i * 48]));
    auto b = cb->entry(cb->EncodeExhaustive(&test[i * 48]));
    for (int j = 0; j < 48; ++j) {
      e += double(test[i * 48 + j] - a[j]) * (test[i * 48 + j] - a[j]);
      ex += double(test[i * 48 + j] - b[j]) * (test[i * 48 + j] - b[j]);
    }
  }
  state.counters["test_mse"] = e / (2000 * 48);
  state.counters["test_mse_exhaustive"] = ex / (2000 * 48);
}
BENCHMARK(BM_VqEncode)->Arg(1)->Arg(4)->Arg(16)->Arg(64)->Unit(benchmark::kMillisecond)->Iterations(1);

std::vector<uint8_t> TestImage(int w, int h, bool noisy) {
  std::mt19937 rng(5);
  std::vector<uint8_t> img(size_t(w) * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < 3; ++k) {
        double v = 128 + 100 * std::sin(0.02 * x + 0.7 * k) * std::cos(0.015 * y);
        if (noisy) v += std::normal_distribution<double>(0, 20)(rng);
        img[(size_t(y) * w + x) * 3 + k] = static_cast<uint8_t>(std::clamp(v, 0.0, 255.0));
      }
  return img;
}

void BM_ImageEncode(benchmark::State& state) {
  const int w = 256, h = 256;
  const bool noisy = state.range(0) != 0;
  auto img = TestImage(w, h, noisy);
  size_t bytes = 0;
  for (auto _ : state) {
    auto enc = EncodeImage(img.data(), w, h, 3);
    bytes = enc->size();
  }
  state.counters["bytes"] = static_cast<double>(bytes);
  state.counters["ratio"] = static_cast<double>(img.size()) / bytes;
  state.SetLabel(noisy ? "noisy" : "smooth");
}
BENCHMARK(BM_ImageEncode)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace lf::codec

BENCHMARK_MAIN();
