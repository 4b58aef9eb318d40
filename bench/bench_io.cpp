// I/O throughput, read as ratios within one run (the machine is shared and noisy):
//   import / read    cost of parsing a GetSensorData log relative to just decompressing it
//   csv parse / MB   the recording reader on a synthetic magnetometer stream
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>

#include "mfm/io/csv.hpp"
#include "mfm/io/getsensordata.hpp"
#include "mfm/io/text_file.hpp"

namespace {

std::filesystem::path ipin_log() {
  const char* env = std::getenv("MFM_DATA_DIR");
  return std::filesystem::path(env ? env : MFM_BENCH_DATA_DIR) /
         "ipin2023_track3/logs/IPIN2023_T3_TrainingTrial01_repetition01.txt.gz";
}

void BM_ReadGzipLog(benchmark::State& state) {
  const auto log = ipin_log();
  if (!std::filesystem::exists(log)) return state.SkipWithError("IPIN data not found (set MFM_DATA_DIR)");
  std::size_t bytes = 0;
  for (auto _ : state) {
    const std::string s = mfm::io::read_text_file(log);
    bytes += s.size();
    benchmark::DoNotOptimize(s.data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(bytes));
}
BENCHMARK(BM_ReadGzipLog)->Unit(benchmark::kMillisecond);

void BM_ImportGetSensorData(benchmark::State& state) {
  const auto log = ipin_log();
  if (!std::filesystem::exists(log)) return state.SkipWithError("IPIN data not found (set MFM_DATA_DIR)");
  mfm::io::GetSensorDataOptions opt;
  opt.origin = {49.46115181, 11.11114911, 0.0};
  for (auto _ : state) {
    const auto rec = mfm::io::import_getsensordata(log, opt);
    benchmark::DoNotOptimize(rec.acc_mps2.data());
  }
}
BENCHMARK(BM_ImportGetSensorData)->Unit(benchmark::kMillisecond);

void BM_ParseMagCsv(benchmark::State& state) {
  using Q = mfm::io::Quantity;
  const std::vector<mfm::io::ColumnSpec> schema{
      {"t", Q::Time}, {"mx", Q::MagneticField}, {"my", Q::MagneticField}, {"mz", Q::MagneticField}};
  mfm::io::Table t;
  t.cols = 4;
  for (int i = 0; i < 12000; ++i) t.values.insert(t.values.end(), {0.02 * i, -2.1 + 1e-3 * i, -34.14, -45.42 + 1e-4 * i});
  const std::string text = mfm::io::format_csv(t, schema);
  for (auto _ : state) {
    const auto parsed = mfm::io::parse_csv(text, schema, "bench.csv");
    benchmark::DoNotOptimize(parsed.values.data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * text.size()));
}
BENCHMARK(BM_ParseMagCsv)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
