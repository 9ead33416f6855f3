// lftool model: inspects and verifies model files (.lfm, common/codec/FORMAT.md).
//   lftool model info FILE.lfm [--json] [--chunks] [--no-verify]
//   lftool model verify FILE.lfm [--json]
//   lftool model recode IN.lfm -o OUT.lfm [--coding 0|1|2|3]   (2SP, lftool_model_2sp.cc)
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/codec/model_file.h"
#include "common/model/spp_model.h"
#include "common/model/two_sphere.h"
#include "common/util/flags.h"
#include "common/util/subcommands.h"
#include "server/lftool/commands.h"
#include "server/lftool/model_describe.h"

namespace lf::tool {

namespace {

using codec::ChunkInfo;
using codec::ModelReader;

void ModelUsage(FILE* out) {
  std::fputs(
      "Usage: lftool model info FILE.lfm [--json] [--chunks] [--no-verify]\n"
      "       lftool model verify FILE.lfm [--json]\n"
      "       lftool model recode IN.lfm -o OUT.lfm [--coding 0|1|2|3] [--zstd-level L] [--json]\n\n"
      "info:   kind, name, levels, nodes/pencils per level, chunks and bytes per level,\n"
      "        build statistics, codebooks; verifies every checksum unless --no-verify.\n"
      "verify: checks every checksum, decompresses every chunk and decodes every\n"
      "        payload as its model kind does (2SP: the node records, codewords against\n"
      "        the codebooks, counts against the level above; SPP: every pencil's\n"
      "        image, layers and depth against the params and its parent); exits 1\n"
      "        naming the first bad chunk. It holds the decoded model in memory.\n"
      "recode: re-codes the chunks of a 2SP model into chunk coding 1 (plain), 2 (rANS\n"
      "        streams) or 3 (streams, context-coded where smaller); the default 0 takes\n"
      "        per chunk coding 3 or 1, whichever is smaller; the decoded model is the same.\n",
      out);
}

// Verifies every chunk's CRC and decompresses it (size checks); with
// `payloads`, also decodes every payload with its kind's decoder (the one the
// renderers use), so a chunk of garbage with valid checksums is found.
// Returns the first error.
Status VerifyAndDecodeAll(const ModelReader& r, bool payloads) {
  for (uint32_t i = 0; i < r.chunks().size(); ++i) {
    LF_RETURN_IF_ERROR(r.VerifyChunk(i));
    auto raw = r.ReadChunk(i);
    if (!raw.ok()) return raw.status();
  }
  if (!payloads) return Status::Ok();
  if (r.kind() == codec::ModelKind::kTwoSphere) {
    auto m = model::DecodeTwoSphere(r);
    return m.ok() ? Status::Ok() : m.status();
  }
  auto m = model::SppModel::FromReader(r);
  return m.ok() ? Status::Ok() : m.status();
}

nlohmann::json Describe(const ModelReader& r, bool with_chunks, const Status* verified) {
  const auto& h = r.header();
  nlohmann::json j;
  j["file"] = r.name();
  j["kind"] = codec::ModelKindName(r.kind());
  j["name"] = h.name();
  j["scene"] = h.scene();
  j["file_bytes"] = r.file_bytes().size();
  j["header_bytes"] = r.header_message().size();
  j["max_level"] = h.max_level();
  j["nodes_per_level"] = std::vector<uint64_t>(h.nodes_per_level().begin(), h.nodes_per_level().end());
  j["bounds"] = {{"center", {h.bounds().center_x(), h.bounds().center_y(), h.bounds().center_z()}},
                 {"radius", h.bounds().radius()}};
  j["transform"] = {{"scale", h.transform().scale()},
                    {"translation", {h.transform().translation_x(), h.transform().translation_y(),
                                     h.transform().translation_z()}}};
  struct Level { uint64_t chunks = 0, stored = 0, raw = 0; };
  std::map<uint32_t, Level> levels;
  uint64_t stored = 0, raw = 0;
  for (const ChunkInfo& c : r.chunks()) {
    Level& l = levels[c.level];
    ++l.chunks;
    l.stored += c.stored_size;
    l.raw += c.raw_size;
    stored += c.stored_size;
    raw += c.raw_size;
  }
  nlohmann::json lv = nlohmann::json::array();
  for (const auto& [level, l] : levels)
    lv.push_back({{"level", level}, {"chunks", l.chunks}, {"stored_bytes", l.stored},
                  {"raw_bytes", l.raw}});
  j["chunk_count"] = r.chunks().size();
  j["stored_bytes"] = stored;
  j["raw_bytes"] = raw;
  j["levels"] = lv;
  if (h.build_json().empty()) {
    j["build"] = nullptr;
  } else {
    auto parsed = nlohmann::json::parse(h.build_json(), nullptr, false);
    j["build"] = parsed.is_discarded() ? nlohmann::json(h.build_json()) : parsed;
  }
  nlohmann::json cbs = nlohmann::json::array();
  for (const auto& c : h.codebooks())
    cbs.push_back({{"name", c.name()},
                   {"dimension", c.dimension()},
                   {"count", c.count()},
                   {"encoding", c.encoding() == lf::model::Codebook::UINT8 ? "uint8" : "float32"},
                   {"data_bytes", c.data().size()},
                   {"tree_bytes", c.tree().size()},
                   {"quantization_max_error", c.quantization_max_error()},
                   {"train_mse", c.train_mse()},
                   {"train_vectors", c.train_vectors()}});
  j["codebooks"] = cbs;
  j["params_bytes"] = h.params().size();
  j["params"] = DescribeParams(r.kind(), h.params());
  if (verified) {
    j["checksums_verified"] = verified->ok();
    if (!verified->ok()) j["verify_error"] = verified->ToString();
  } else {
    j["checksums_verified"] = nullptr;
  }
  if (with_chunks) {
    nlohmann::json cs = nlohmann::json::array();
    for (const ChunkInfo& c : r.chunks()) {
      char crc[16];
      std::snprintf(crc, sizeof crc, "%08x", c.crc32c);
      cs.push_back({{"index", c.index}, {"level", c.level}, {"key", c.key}, {"offset", c.offset},
                    {"stored_size", c.stored_size}, {"raw_size", c.raw_size}, {"crc32c", crc},
                    {"compression", codec::CompressionName(c.compression)}});
    }
    j["chunks"] = cs;
  }
  return j;
}

void PrintText(const nlohmann::json& j) {
  std::printf("file        %s\n", j["file"].get<std::string>().c_str());
  std::printf("kind        %s\n", j["kind"].get<std::string>().c_str());
  std::printf("name        %s\n", j["name"].get<std::string>().c_str());
  if (!j["scene"].get<std::string>().empty())
    std::printf("scene       %s\n", j["scene"].get<std::string>().c_str());
  std::printf("bytes       %llu (header %llu, chunks %llu stored / %llu raw)\n",
              j["file_bytes"].get<unsigned long long>(), j["header_bytes"].get<unsigned long long>(),
              j["stored_bytes"].get<unsigned long long>(), j["raw_bytes"].get<unsigned long long>());
  std::printf("max level   %u\n", j["max_level"].get<unsigned>());
  std::printf("per level   %s\n", j["nodes_per_level"].dump().c_str());
  std::printf("chunks      %llu\n", j["chunk_count"].get<unsigned long long>());
  for (const auto& l : j["levels"])
    std::printf("  level %2u: %6llu chunks, %12llu stored bytes, %12llu raw bytes\n",
                l["level"].get<unsigned>(), l["chunks"].get<unsigned long long>(),
                l["stored_bytes"].get<unsigned long long>(), l["raw_bytes"].get<unsigned long long>());
  for (const auto& c : j["codebooks"])
    std::printf("codebook    %s: %u x %u %s, train mse %.3g, quantisation error %.3g\n",
                c["name"].get<std::string>().c_str(), c["count"].get<unsigned>(),
                c["dimension"].get<unsigned>(), c["encoding"].get<std::string>().c_str(),
                c["train_mse"].get<double>(), c["quantization_max_error"].get<double>());
  // SPP: the error measures per level and the colour coding, readable.
  if (j["params"].is_object() && j["params"].contains("levels") && j["params"]["levels"].is_array()) {
    const auto& p = j["params"];
    if (p.contains("colour")) std::printf("colour      %s\n", p["colour"].get<std::string>().c_str());
    std::printf("errors      level  leaf pencils  angular bound  longitudinal mean / max  depth rms\n");
    for (const auto& e : p["levels"])
      std::printf("            %5u  %12llu  %9.3f deg  %10.3g / %-10.3g  %9.3g\n", e["level"].get<unsigned>(),
                  e["leaf_pencils"].get<unsigned long long>(), e["angular_bound_deg"].get<double>(),
                  e["longitudinal_mean"].get<double>(), e["longitudinal_max"].get<double>(),
                  e["depth_rms_mean"].get<double>());
    if (p.contains("depth_max_error"))
      std::printf("depth       quantisation error <= %.3g (unit-sphere units)\n", p["depth_max_error"].get<double>());
  }
  if (!j["build"].is_null()) std::printf("build       %s\n", j["build"].dump().c_str());
  if (!j["params"].is_null()) std::printf("params      %s\n", j["params"].dump().c_str());
  if (j["checksums_verified"].is_null())
    std::printf("checksums   not verified\n");
  else if (j["checksums_verified"].get<bool>())
    std::printf("checksums   ok\n");
  else
    std::printf("checksums   FAILED: %s\n", j["verify_error"].get<std::string>().c_str());
  if (j.contains("chunks"))
    for (const auto& c : j["chunks"])
      std::printf("  chunk %6u level %2u key %016llx offset %10llu stored %9u raw %9u %s crc %s\n",
                  c["index"].get<unsigned>(), c["level"].get<unsigned>(),
                  c["key"].get<unsigned long long>(), c["offset"].get<unsigned long long>(),
                  c["stored_size"].get<unsigned>(), c["raw_size"].get<unsigned>(),
                  c["compression"].get<std::string>().c_str(), c["crc32c"].get<std::string>().c_str());
}

int RunInfo(int argc, char** argv) {
  Flags f("lftool model info", "Describes a model file (.lfm).");
  bool json = false, chunks = false, no_verify = false;
  std::vector<std::string> files;
  f.Add("--json", &json, "print one JSON object");
  f.Add("--chunks", &chunks, "list every chunk of the chunk table");
  f.Add("--no-verify", &no_verify, "skip checking the chunk checksums");
  f.AllowPositional("FILE.lfm", &files);
  f.RequirePositional(1, "one FILE.lfm");
  if (int rc = f.ParseOrExit(argc, argv); rc >= 0) return rc;
  auto r = ModelReader::Open(files[0]);
  if (!r.ok()) {
    std::fprintf(stderr, "lftool model info: %s\n", r.status().ToString().c_str());
    return 1;
  }
  Status verified;
  if (!no_verify) verified = VerifyAndDecodeAll(*r, /*payloads=*/false);
  nlohmann::json j = Describe(*r, chunks, no_verify ? nullptr : &verified);
  if (json)
    std::printf("%s\n", j.dump(2).c_str());
  else
    PrintText(j);
  return verified.ok() ? 0 : 1;
}

int RunVerify(int argc, char** argv) {
  Flags f("lftool model verify",
          "Checks every checksum of a model file, decompresses every chunk and decodes every payload; exit 1 on "
          "damage.");
  bool json = false;
  std::vector<std::string> files;
  f.Add("--json", &json, "print one JSON object");
  f.AllowPositional("FILE.lfm", &files);
  f.RequirePositional(1, "one FILE.lfm");
  if (int rc = f.ParseOrExit(argc, argv); rc >= 0) return rc;
  auto r = ModelReader::Open(files[0]);
  Status s = r.ok() ? VerifyAndDecodeAll(*r, /*payloads=*/true) : r.status();
  size_t n = r.ok() ? r->chunks().size() : 0;
  if (json) {
    nlohmann::json j = {{"file", files[0]}, {"ok", s.ok()}, {"chunks", n}};
    if (!s.ok()) j["error"] = s.ToString();
    std::printf("%s\n", j.dump(2).c_str());
  } else if (s.ok()) {
    std::printf("%s: ok, %zu chunks verified (checksums, decompression, payloads decoded)\n", files[0].c_str(), n);
  }
  if (!s.ok()) {
    std::fprintf(stderr, "lftool model verify: %s\n", s.ToString().c_str());
    return 1;
  }
  return 0;
}

}  // namespace

int RunModel(int argc, char** argv) {
  static const Subcommand kSubcommands[] = {{"info", RunInfo}, {"verify", RunVerify}, {"recode", RunModelRecode2sp}};
  return RunSubcommand({"lftool model", "subcommand", ModelUsage}, kSubcommands, argc, argv);
}

}  // namespace lf::tool
