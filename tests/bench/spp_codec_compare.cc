// spp_codec_compare: compression of the same SPP pencil images by our codec
// (lossless: row prediction + zstd + warped-parent residuals; lossy: WebP with
// the stencil's don't-care texels filled, stencil lossless), per-image JPEG
// (libjpeg-turbo, optimised Huffman, 4:2:0) and per-image WebP (libwebp, the
// image as it is). Bytes count the colour only (the stencil and depth, stored
// losslessly by our codec, are printed separately); PSNR is over the
// stencil-covered texels of all images together; ratio is against 24-bit raw
// of every texel. Bytes at equal PSNR: each codec's rate-distortion curve
// interpolated (log bytes linear in dB) at 38 and 40 dB. The model curves
// (near-lossless + warp, rate target with and without warp) code the pencils
// exactly as lfbuild stores them, levels in order against decoded parents;
// the rate-target table adds the whole chunk payloads (colour + lossless
// stencil and depth) against the same 24-bit raw.
//
//   spp_codec_compare --scene spheres --level 3 --resolution 96
//   spp_codec_compare --model m.lfm          (a lossless model's images)
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <jpeglib.h>
#include <jxl/decode.h>
#include <jxl/encode.h>
#include <webp/decode.h>
#include <webp/encode.h>

#include "common/acquire/build_spp.h"
#include "common/acquire/scene.h"
#include "common/acquire/tracer.h"
#include "common/codec/image_codec.h"
#include "common/codec/lossy_image.h"
#include "common/codec/model_file.h"
#include "common/model/spp_model.h"
#include "common/render/image.h"
#include "common/render/image_io.h"
#include "common/util/file.h"
#include "common/util/flags.h"
#include "common/util/parallel.h"

namespace lf {
namespace {

struct Img {
  const uint8_t* rgb;
  const uint8_t* mask;
  uint32_t w, h;
};

struct Point {
  std::string codec;
  int quality;
  uint64_t bytes;
  double psnr;
  double encode_ms = 0;  // mean per image (encode + decode), --next-codecs only
};

std::vector<uint8_t> JpegEncode(const Img& im, int q, bool full_chroma = false) {
  jpeg_compress_struct c;
  jpeg_error_mgr err;
  c.err = jpeg_std_error(&err);
  jpeg_create_compress(&c);
  unsigned char* mem = nullptr;
  unsigned long size = 0;
  jpeg_mem_dest(&c, &mem, &size);
  c.image_width = im.w;
  c.image_height = im.h;
  c.input_components = 3;
  c.in_color_space = JCS_RGB;
  jpeg_set_defaults(&c);
  jpeg_set_quality(&c, q, TRUE);
  if (full_chroma)
    for (int i = 0; i < 3; ++i) c.comp_info[i].h_samp_factor = c.comp_info[i].v_samp_factor = 1;
  c.optimize_coding = TRUE;
  jpeg_start_compress(&c, TRUE);
  while (c.next_scanline < c.image_height) {
    JSAMPROW row = const_cast<uint8_t*>(im.rgb + 3 * size_t{c.next_scanline} * im.w);
    jpeg_write_scanlines(&c, &row, 1);
  }
  jpeg_finish_compress(&c);
  std::vector<uint8_t> out(mem, mem + size);
  jpeg_destroy_compress(&c);
  free(mem);
  return out;
}

std::vector<uint8_t> JpegDecode(const std::vector<uint8_t>& b, const Img& im) {
  jpeg_decompress_struct d;
  jpeg_error_mgr err;
  d.err = jpeg_std_error(&err);
  jpeg_create_decompress(&d);
  jpeg_mem_src(&d, b.data(), b.size());
  jpeg_read_header(&d, TRUE);
  d.out_color_space = JCS_RGB;
  jpeg_start_decompress(&d);
  std::vector<uint8_t> out(3 * size_t{im.w} * im.h);
  while (d.output_scanline < d.output_height) {
    JSAMPROW row = out.data() + 3 * size_t{d.output_scanline} * im.w;
    jpeg_read_scanlines(&d, &row, 1);
  }
  jpeg_finish_decompress(&d);
  jpeg_destroy_decompress(&d);
  return out;
}

// WebP lossless with near-lossless preprocessing (level 100 = lossless, lower = more loss).
std::vector<uint8_t> WebpNearLossless(const Img& im, int level, bool fill) {
  std::vector<uint8_t> src(im.rgb, im.rgb + 3 * size_t{im.w} * im.h);
  if (fill) codec::FillUncovered(src.data(), im.mask, im.w, im.h);
  WebPConfig config;
  WebPConfigInit(&config);
  config.lossless = 1;
  config.near_lossless = level;
  config.quality = 75;
  config.method = 4;
  WebPPicture pic;
  WebPPictureInit(&pic);
  pic.use_argb = 1;
  pic.width = im.w;
  pic.height = im.h;
  WebPPictureImportRGB(&pic, src.data(), 3 * im.w);
  WebPMemoryWriter wr;
  WebPMemoryWriterInit(&wr);
  pic.writer = WebPMemoryWrite;
  pic.custom_ptr = &wr;
  WebPEncode(&config, &pic);
  WebPPictureFree(&pic);
  std::vector<uint8_t> out(wr.mem, wr.mem + wr.size);
  WebPMemoryWriterClear(&wr);
  return out;
}

// JPEG XL (libjxl, bare codestream, one thread) at a Butteraugli distance
// (smaller = better) and an effort 1..9, of the filled image.
std::vector<uint8_t> JxlEncode(const Img& im, float distance, int effort) {
  std::vector<uint8_t> src(im.rgb, im.rgb + 3 * size_t{im.w} * im.h);
  codec::FillUncovered(src.data(), im.mask, im.w, im.h);
  JxlEncoder* enc = JxlEncoderCreate(nullptr);
  JxlBasicInfo info;
  JxlEncoderInitBasicInfo(&info);
  info.xsize = im.w;
  info.ysize = im.h;
  info.bits_per_sample = 8;
  info.num_color_channels = 3;
  info.uses_original_profile = JXL_FALSE;
  JxlEncoderSetBasicInfo(enc, &info);
  JxlColorEncoding ce;
  JxlColorEncodingSetToSRGB(&ce, JXL_FALSE);
  JxlEncoderSetColorEncoding(enc, &ce);
  JxlEncoderFrameSettings* fs = JxlEncoderFrameSettingsCreate(enc, nullptr);
  JxlEncoderSetFrameDistance(fs, distance);
  JxlEncoderFrameSettingsSetOption(fs, JXL_ENC_FRAME_SETTING_EFFORT, effort);
  JxlPixelFormat pf = {3, JXL_TYPE_UINT8, JXL_NATIVE_ENDIAN, 0};
  JxlEncoderAddImageFrame(fs, &pf, src.data(), src.size());
  JxlEncoderCloseInput(enc);
  std::vector<uint8_t> out(64 * 1024);
  uint8_t* next = out.data();
  size_t avail = out.size();
  JxlEncoderStatus st;
  while ((st = JxlEncoderProcessOutput(enc, &next, &avail)) == JXL_ENC_NEED_MORE_OUTPUT) {
    size_t used = next - out.data();
    out.resize(out.size() * 2);
    next = out.data() + used;
    avail = out.size() - used;
  }
  out.resize(st == JXL_ENC_SUCCESS ? next - out.data() : 0);
  JxlEncoderDestroy(enc);
  return out;
}

std::vector<uint8_t> JxlDecode(const std::vector<uint8_t>& b, const Img& im) {
  std::vector<uint8_t> out(3 * size_t{im.w} * im.h);
  JxlDecoder* d = JxlDecoderCreate(nullptr);
  JxlDecoderSubscribeEvents(d, JXL_DEC_FULL_IMAGE);
  JxlDecoderSetInput(d, b.data(), b.size());
  JxlDecoderCloseInput(d);
  JxlPixelFormat pf = {3, JXL_TYPE_UINT8, JXL_NATIVE_ENDIAN, 0};
  for (;;) {
    JxlDecoderStatus s = JxlDecoderProcessInput(d);
    if (s == JXL_DEC_NEED_IMAGE_OUT_BUFFER) JxlDecoderSetImageOutBuffer(d, &pf, out.data(), out.size());
    else if (s == JXL_DEC_FULL_IMAGE || s == JXL_DEC_SUCCESS || s == JXL_DEC_ERROR || s == JXL_DEC_NEED_MORE_INPUT) break;
  }
  JxlDecoderDestroy(d);
  return out;
}

// Sum of squared errors and sample count over the covered texels.
void CoveredError(const Img& im, const std::vector<uint8_t>& dec, double* se, uint64_t* n) {
  for (size_t k = 0; k < size_t{im.w} * im.h; ++k)
    if (im.mask[k])
      for (int c = 0; c < 3; ++c) {
        double e = double(dec[3 * k + c]) - im.rgb[3 * k + c];
        *se += e * e;
        ++*n;
      }
}

// Encodes every image with `enc` (returns the blob and the decoded image).
template <typename Fn>
Point Run(const std::string& name, int q, const std::vector<Img>& imgs, Fn&& enc) {
  std::vector<uint64_t> bytes(imgs.size());
  std::vector<double> se(imgs.size());
  std::vector<uint64_t> cnt(imgs.size());
  std::vector<double> ms(imgs.size());
  ParallelFor(static_cast<int64_t>(imgs.size()), 0, [&](int64_t i) {
    std::vector<uint8_t> dec;
    const auto t0 = std::chrono::steady_clock::now();
    bytes[i] = enc(imgs[i], &dec);
    ms[i] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    CoveredError(imgs[i], dec, &se[i], &cnt[i]);
  }, 8);
  Point p{name, q, 0, 0};
  for (double m : ms) p.encode_ms += m / imgs.size();
  double s = 0;
  uint64_t n = 0;
  for (size_t i = 0; i < imgs.size(); ++i) p.bytes += bytes[i], s += se[i], n += cnt[i];
  p.psnr = s == 0 ? INFINITY : 10 * std::log10(255.0 * 255.0 / (s / n));
  return p;
}

// Bytes at `db` on a codec's curve (log bytes linear in PSNR); <0 if out of range.
double BytesAt(std::vector<Point> pts, double db) {
  std::sort(pts.begin(), pts.end(), [](const Point& a, const Point& b) { return a.psnr < b.psnr; });
  for (size_t i = 0; i + 1 < pts.size(); ++i)
    if (pts[i].psnr <= db && db <= pts[i + 1].psnr && std::isfinite(pts[i + 1].psnr)) {
      double t = (db - pts[i].psnr) / std::max(1e-9, pts[i + 1].psnr - pts[i].psnr);
      return std::exp((1 - t) * std::log(double(pts[i].bytes)) + t * std::log(double(pts[i + 1].bytes)));
    }
  return -1;
}

// One curve point of a codec that codes the model's pencils in level order
// against their parents as DECODED (as lfbuild does): colour bytes, PSNR over
// the covered texels, the whole chunk payloads (colour + stencil + depth +
// chunk headers), the smallest per-image PSNR and the layers per coding.
struct ModelPoint {
  Point point;
  uint64_t chunks = 0;
  double min_image_psnr = INFINITY;
  std::array<uint64_t, 7> codings{};
  std::vector<model::SppPencil> decoded;  // kept when asked (the figure)
};

template <typename Enc>
StatusOr<ModelPoint> ModelCurve(const model::SppModel& m, const std::string& name, int param, Enc&& enc,
                                bool keep_decoded = false) {
  const size_t np = m.pencil_count();
  std::vector<model::SppPencil> dec(np);
  std::vector<model::SppChunkStats> stats(np);
  std::vector<double> se(np), min_psnr(np, INFINITY);
  std::vector<uint64_t> cnt(np);
  std::vector<Status> errs(np);
  for (int lv = 0; lv <= m.max_level(); ++lv)
    ParallelFor(static_cast<int64_t>(np), 0, [&](int64_t i) {
      const auto& p = m.pencil(i);
      if (p.id.level() != lv) return;
      const model::SppPencil* parent = p.id.level() > 0 ? &dec[m.ImageOf(p.id.Parent())] : nullptr;
      auto c = enc(p, parent, &stats[i]);
      if (!c.ok()) { errs[i] = c.status(); return; }
      auto r = model::DecodeSppChunk(*c, p.id, p.layers.size(), m.has_depth(), model::kSppMaxResolution, parent);
      if (!r.ok()) { errs[i] = r.status(); return; }
      dec[i] = std::move(r).value();
      for (size_t li = 0; li < p.layers.size(); ++li) {
        const auto& l = p.layers[li];
        CoveredError({l.rgb.data(), l.stencil.data(), p.frame.width, p.frame.height}, dec[i].layers[li].rgb, &se[i],
                     &cnt[i]);
        min_psnr[i] = std::min(min_psnr[i], codec::CoveredPsnr(l.rgb.data(), dec[i].layers[li].rgb.data(),
                                                               l.stencil.data(), p.frame.texels()));
      }
    }, 2);
  for (const auto& e : errs) LF_RETURN_IF_ERROR(e);
  ModelPoint mp;
  mp.point = Point{name, param, 0, 0};
  double s2 = 0;
  uint64_t n2 = 0;
  for (size_t i = 0; i < np; ++i) {
    mp.point.bytes += stats[i].image_chosen;
    mp.chunks += stats[i].chunk;
    s2 += se[i];
    n2 += cnt[i];
    mp.min_image_psnr = std::min(mp.min_image_psnr, min_psnr[i]);
    for (size_t c = 0; c < mp.codings.size(); ++c) mp.codings[c] += stats[i].coding_layers[c];
  }
  mp.point.psnr = s2 == 0 ? INFINITY : 10 * std::log10(255.0 * 255.0 / (s2 / n2));
  if (keep_decoded) mp.decoded = std::move(dec);
  return mp;
}

// The figure: one child pencil side by side, left to right: the true image,
// P (its parent's decoded image warped to it, what coding 6 shows), the
// rate-target decode, and |decode - truth| x 8. Uncovered texels grey.
Status WriteFigure(const model::SppModel& m, const ModelPoint& t, size_t pencil, const std::string& path) {
  const auto& p = m.pencil(pencil);
  const auto& l = p.layers[0];
  const model::SppPencil& parent = t.decoded[m.ImageOf(p.id.Parent())];
  const size_t n = p.frame.texels();
  std::vector<uint8_t> pred(3 * n);
  model::SppLayer dl = t.decoded[pencil].layers[0];
  model::WarpPredictionDense(parent, 0, p.frame, dl, pred.data());
  const int w = static_cast<int>(p.frame.width), h = static_cast<int>(p.frame.height), gap = 4;
  Image8 fig(4 * w + 3 * gap, h);
  std::fill(fig.rgb.begin(), fig.rgb.end(), 255);
  for (int panel = 0; panel < 4; ++panel)
    for (int j = 0; j < h; ++j)
      for (int i = 0; i < w; ++i) {
        size_t k = static_cast<size_t>(j) * w + i;
        uint8_t* o = &fig.rgb[3 * (static_cast<size_t>(j) * fig.width + panel * (w + gap) + i)];
        for (int c = 0; c < 3; ++c) {
          int v = 128;
          if (l.stencil[k]) {
            if (panel == 0) v = l.rgb[3 * k + c];
            if (panel == 1) v = pred[3 * k + c];
            if (panel == 2) v = dl.rgb[3 * k + c];
            if (panel == 3) v = std::min(255, 8 * std::abs(int(dl.rgb[3 * k + c]) - int(l.rgb[3 * k + c])));
          }
          o[c] = static_cast<uint8_t>(v);
        }
      }
  std::printf("figure: pencil %llu (level %d), coded %s, P alone %.2f dB, decoded %.2f dB -> %s\n",
              (unsigned long long)p.id.id(), p.id.level(), "at the rate target",
              codec::CoveredPsnr(l.rgb.data(), pred.data(), l.stencil.data(), n),
              codec::CoveredPsnr(l.rgb.data(), dl.rgb.data(), l.stencil.data(), n), path.c_str());
  return WritePng8(path, fig);
}

std::vector<int> ParseList(const std::string& s) {
  std::vector<int> v;
  size_t p = 0;
  while (p < s.size()) {
    size_t e = s.find(',', p);
    if (e == std::string::npos) e = s.size();
    v.push_back(std::stoi(s.substr(p, e - p)));
    p = e + 1;
  }
  return v;
}

int Main(int argc, char** argv) {
  Flags flags("spp_codec_compare",
              "Compression of an SPP model's pencil images: ours (lossless, lossy WebP + stencil)\n"
              "vs per-image JPEG (libjpeg-turbo) and per-image WebP (libwebp); bytes at equal PSNR.");
  std::string scene = "spheres", model_path, plane = "depth", quals = "10,20,30,40,50,60,70,80,90,95",
              jquals = "10,20,30,40,50,60,70,80,90,95", targets = "32,35,38,41";
  int level = 3, resolution = 96;
  std::string figure;
  int64_t figure_pencil = 0;
  bool residuals = false;
  flags.Add("--scene", &scene, "built-in scene or mesh file to build a lossless SPP model of");
  flags.Add("--model", &model_path, "use this (lossless) model's images instead of building");
  flags.Add("--level", &level, "SPP level of the built model");
  flags.Add("--resolution", &resolution, "texels along the longer image axis");
  flags.AddChoice("--plane", &plane, {"center", "fit", "depth", "multi"}, "plane option of the built model");
  flags.Add("--qualities", &quals, "WebP qualities (ours and plain WebP), comma-separated");
  flags.Add("--jpeg-qualities", &jquals, "JPEG qualities, comma-separated");
  flags.Add("--targets", &targets, "rate targets in dB (ours, --target-psnr), comma-separated");
  bool next = false;
  std::string cqs = "20,26,32,38,44", dists = "1,1.5,2,3,4", speeds = "6,8,9", efforts = "3,5,7";
  double at_db = 36;
  flags.Add("--next-codecs", &next, "only compare WebP (as the rate target tunes it), AV1 (libaom, 4:4:4 and "
                                     "4:2:0) and JPEG XL (libjxl) on the images, with encode time, and exit");
  flags.Add("--cqs", &cqs, "--next-codecs: AV1 cq levels, comma-separated");
  flags.Add("--distances", &dists, "--next-codecs: JPEG XL distances (x10 in the table), comma-separated");
  flags.Add("--speeds", &speeds, "--next-codecs: AV1 speeds (cpu-used), comma-separated");
  flags.Add("--efforts", &efforts, "--next-codecs: JPEG XL efforts, comma-separated");
  flags.Add("--residuals", &residuals, "--next-codecs: code the children's residuals against their lossless "
            "parent's dense warp (as coding 5 stores them) instead of the whole images");
  flags.Add("--at-db", &at_db, "--next-codecs: the PSNR at which bytes are compared");
  flags.Add("--figure", &figure, "only write a PNG of one child pencil at the first rate target (truth, warped "
                                 "decoded parent, decode, error x8) and exit");
  flags.Add("--figure-pencil", &figure_pencil, "--figure: index of the pencil (a child; 0 = the first child with "
                                               "the most covered texels)");
  if (int rc = flags.ParseOrExit(argc, argv); rc >= 0) return rc;
  const auto start = std::chrono::steady_clock::now();

  std::vector<uint8_t> file;
  uint64_t lossless_stored = 0, stencil_bytes = 0, depth_bytes = 0;
  if (model_path.empty()) {
    SppBuildOptions o;
    o.level = level;
    o.resolution = resolution;
    o.plane = *model::ParseSppPlane(plane);
    o.scene = scene;
    o.name = scene;
    auto sc = LoadScene(scene);
    if (!sc.ok()) return std::fprintf(stderr, "%s\n", sc.status().ToString().c_str()), 1;
    auto tr = Tracer::Create(std::move(sc).value());
    if (!tr.ok()) return std::fprintf(stderr, "%s\n", tr.status().ToString().c_str()), 1;
    auto r = BuildSpp(**tr, o);
    if (!r.ok()) return std::fprintf(stderr, "%s\n", r.status().ToString().c_str()), 1;
    file = std::move(r->file);
    lossless_stored = r->report["bytes"]["image_stored"].get<uint64_t>();
    stencil_bytes = r->report["bytes"]["stencil"].get<uint64_t>();
    depth_bytes = r->report["bytes"]["depth"].get<uint64_t>();
  } else {
    auto b = ReadFileBytes(model_path);
    if (!b.ok()) return std::fprintf(stderr, "%s\n", b.status().ToString().c_str()), 1;
    file = std::move(b).value();
  }
  auto rd = codec::ModelReader::FromBytes(file, model_path.empty() ? scene : model_path);
  if (!rd.ok()) return std::fprintf(stderr, "%s\n", rd.status().ToString().c_str()), 1;
  auto m = model::SppModel::FromReader(*rd);
  if (!m.ok()) return std::fprintf(stderr, "%s\n", m.status().ToString().c_str()), 1;
  if (m->params().quality() != 0 || m->params().max_error() != 0) return std::fprintf(stderr, "--model must be a lossless model\n"), 1;

  std::vector<Img> imgs;
  uint64_t texels = 0, covered = 0;
  std::vector<std::vector<uint8_t>> residual_store;  // --residuals: the images imgs points into
  if (residuals) residual_store.reserve(m->pencil_count() * model::kSppMaxLayers);
  for (const auto& p : m->pencils())
    for (size_t li = 0; li < p.layers.size(); ++li) {
      const auto& l = p.layers[li];
      if (residuals) {
        if (p.id.level() == 0) continue;
        const model::SppPencil& parent = m->pencil(m->ImageOf(p.id.Parent()));
        const size_t n = p.frame.texels();
        std::vector<uint8_t> dense(3 * n);
        model::WarpPredictionDense(parent, static_cast<int>(li), p.frame, l, dense.data());
        std::vector<uint8_t> res(3 * n);
        codec::MakeLossyResidual(l.rgb.data(), dense.data(), l.stencil.data(), n, res.data());
        residual_store.push_back(std::move(res));
        imgs.push_back({residual_store.back().data(), l.stencil.data(), p.frame.width, p.frame.height});
      } else {
        imgs.push_back({l.rgb.data(), l.stencil.data(), p.frame.width, p.frame.height});
      }
      texels += p.frame.texels();
      for (uint8_t s : l.stencil) covered += s;
    }
  if (lossless_stored == 0) {  // --model: recode to get our lossless sizes
    for (size_t i = 0; i < m->pencil_count(); ++i) {
      const auto& p = m->pencil(i);
      const model::SppPencil* parent = nullptr;
      if (p.id.level() > 0) parent = &m->pencil(m->ImageOf(p.id.Parent()));
      model::SppChunkStats st;
      auto c = model::EncodeSppChunk(p, parent, m->has_depth(), m->params().warp_residual(), 9, &st);
      if (!c.ok()) return std::fprintf(stderr, "%s\n", c.status().ToString().c_str()), 1;
      lossless_stored += st.image_chosen;
      stencil_bytes += st.stencil;
      depth_bytes += st.depth;
    }
  }
  const uint64_t raw = 3 * texels;
  std::printf("scene %s: %zu pencil images, %llu texels (%.1f%% covered), raw 24-bit %llu bytes; "
              "our lossless stencil %llu B, depth %llu B (not in the colour bytes below)\n\n",
              model_path.empty() ? scene.c_str() : model_path.c_str(), imgs.size(),
              (unsigned long long)texels, 100.0 * covered / texels, (unsigned long long)raw,
              (unsigned long long)stencil_bytes, (unsigned long long)depth_bytes);

  if (!figure.empty()) {
    const int t = ParseList(targets).front();
    auto r = ModelCurve(*m, "fig", t, [&](const model::SppPencil& p, const model::SppPencil* parent,
                                          model::SppChunkStats* st) {
      return model::EncodeSppChunk(p, parent, m->has_depth(), true, 19, st, 0, 0, t);
    }, true);
    if (!r.ok()) return std::fprintf(stderr, "%s\n", r.status().ToString().c_str()), 1;
    size_t pick = static_cast<size_t>(figure_pencil);
    if (pick == 0) {  // the deepest-level child with the most covered texels
      size_t best = 0;
      for (size_t i = 0; i < m->pencil_count(); ++i) {
        const auto& p = m->pencil(i);
        if (p.id.level() != m->max_level() || p.id.level() == 0) continue;
        size_t c = 0;
        for (uint8_t v : p.layers[0].stencil) c += v;
        if (c > best) best = c, pick = i;
      }
    }
    if (pick >= m->pencil_count() || m->pencil(pick).id.level() == 0)
      return std::fprintf(stderr, "--figure-pencil must name a child pencil\n"), 1;
    Status s = WriteFigure(*m, *r, pick, figure);
    if (!s.ok()) return std::fprintf(stderr, "%s\n", s.ToString().c_str()), 1;
    return 0;
  }
  if (next) {
    std::vector<std::vector<Point>> cs;
    std::vector<Point> wp;
    for (int q : ParseList(quals))
      wp.push_back(Run("WebP m4 psnr-tuned (fill)", q, imgs, [&](const Img& im, std::vector<uint8_t>* dec) {
        auto b = *codec::EncodeLossyImage(im.rgb, im.mask, im.w, im.h, q, 4, true);
        *dec = *codec::DecodeLossyImage(b, im.w, im.h, im.mask);
        return b.size();
      }));
    cs.push_back(wp);
    for (int sp : ParseList(speeds))
      for (bool c420 : {false, true}) {
        std::vector<Point> av;
        for (int cq : ParseList(cqs))
          av.push_back(Run(std::string("AV1 ") + (c420 ? "4:2:0" : "4:4:4") + " speed " + std::to_string(sp), cq, imgs,
                           [&](const Img& im, std::vector<uint8_t>* dec) {
                             auto b = *codec::EncodeAv1Image(im.rgb, im.mask, im.w, im.h, cq, sp, c420);
                             *dec = *codec::DecodeLossyImage(b, im.w, im.h, im.mask);
                             return b.size();
                           }));
        cs.push_back(av);
      }
    std::vector<double> dl;
    for (size_t p = 0; p < dists.size();) {
      size_t e = dists.find(',', p);
      if (e == std::string::npos) e = dists.size();
      dl.push_back(std::stod(dists.substr(p, e - p)));
      p = e + 1;
    }
    for (int ef : ParseList(efforts)) {
      std::vector<Point> jx;
      for (double d : dl)
        jx.push_back(Run("JPEG XL effort " + std::to_string(ef), static_cast<int>(std::lround(10 * d)), imgs,
                         [&](const Img& im, std::vector<uint8_t>* dec) {
                           auto b = JxlEncode(im, static_cast<float>(d), ef);
                           *dec = JxlDecode(b, im);
                           return b.size();
                         }));
      cs.push_back(jx);
    }
    std::printf("| codec | quality / cq / distance x10 | colour bytes | PSNR covered (dB) | encode+decode ms per image |\n"
                "|---|---|---|---|---|\n");
    for (const auto& c : cs)
      for (const auto& p : c)
        std::printf("| %s | %d | %llu | %.2f | %.1f |\n", p.codec.c_str(), p.quality, (unsigned long long)p.bytes,
                    p.psnr, p.encode_ms);
    std::printf("\n| codec | bytes at %.1f dB | vs WebP | mean ms per image |\n|---|---|---|---|\n", at_db);
    const double wb = BytesAt(cs[0], at_db);
    for (const auto& c : cs) {
      double b = BytesAt(c, at_db), ms = 0;
      for (const auto& p : c) ms += p.encode_ms / c.size();
      std::printf("| %s | %.0f | %.2f | %.1f |\n", c[0].codec.c_str(), b, b > 0 && wb > 0 ? b / wb : 0.0, ms);
    }
    std::printf("\n%.2f s\n", std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    return 0;
  }
  std::vector<std::vector<Point>> curves;
  curves.push_back({Point{"ours lossless", 0, lossless_stored, INFINITY}});
  std::vector<Point> ours, webp, jpeg;
  for (int q : ParseList(quals)) {
    ours.push_back(Run("ours lossy (WebP+fill)", q, imgs, [&](const Img& im, std::vector<uint8_t>* dec) {
      auto b = *codec::EncodeLossyImage(im.rgb, im.mask, im.w, im.h, q);
      *dec = *codec::DecodeLossyImage(b, im.w, im.h, im.mask);
      return b.size();
    }));
    webp.push_back(Run("per-image WebP", q, imgs, [&](const Img& im, std::vector<uint8_t>* dec) {
      auto b = *codec::EncodeLossyImage(im.rgb, nullptr, im.w, im.h, q);
      *dec = *codec::DecodeLossyImage(b, im.w, im.h, nullptr);
      return b.size() - codec::kLossyBlobHeaderSize;  // the bare .webp file
    }));
  }
  for (int q : ParseList(jquals))
    jpeg.push_back(Run("per-image JPEG", q, imgs, [&](const Img& im, std::vector<uint8_t>* dec) {
      auto b = JpegEncode(im, q);
      *dec = JpegDecode(b, im);
      return b.size();
    }));
  std::vector<Point> nl, j444;
  for (int lv : {0, 20, 40, 60, 80, 100})
    nl.push_back(Run("WebP near-lossless (fill)", lv, imgs, [&](const Img& im, std::vector<uint8_t>* dec) {
      auto b = WebpNearLossless(im, lv, true);
      dec->resize(3 * size_t{im.w} * im.h);
      WebPDecodeRGBInto(b.data(), b.size(), dec->data(), dec->size(), 3 * im.w);
      return b.size();
    }));
  for (int q : ParseList(jquals))
    j444.push_back(Run("per-image JPEG 4:4:4", q, imgs, [&](const Img& im, std::vector<uint8_t>* dec) {
      auto b = JpegEncode(im, q, true);
      *dec = JpegDecode(b, im);
      return b.size();
    }));
  std::vector<Point> near;
  for (int d : {1, 2, 3, 4, 5, 6, 8})
    near.push_back(Run("ours near-lossless (max error)", d, imgs, [&](const Img& im, std::vector<uint8_t>* dec) {
      auto b = *codec::EncodeNearLosslessImage(im.rgb, im.mask, im.w, im.h, d);
      *dec = *codec::DecodeNearLosslessImage(b, im.w, im.h, im.mask);
      return b.size();
    }));
  // Near-lossless as the model stores it: children may be predicted from the
  // parent's decoded image warped to them (coding 4), levels in order.
  std::vector<Point> near_warp, target_warp, target_plain;
  std::vector<ModelPoint> target_info;
  for (int d : {2, 3, 4, 5, 6, 8}) {
    auto r = ModelCurve(*m, "ours near-lossless + warp (model)", d, [&](const model::SppPencil& p, const model::SppPencil* parent,
                                                                        model::SppChunkStats* st) {
      return model::EncodeSppChunk(p, parent, m->has_depth(), true, 19, st, 0, d);
    });
    if (!r.ok()) return std::fprintf(stderr, "%s\n", r.status().ToString().c_str()), 1;
    near_warp.push_back(r->point);
  }
  // The rate target (lfbuild spp --target-psnr), with and without the warped
  // parent (skip / lossy residual / near-lossless against it).
  for (int t : ParseList(targets))
    for (bool warp : {true, false}) {
      auto r = ModelCurve(*m, warp ? "ours rate target + warp (model)" : "ours rate target, no warp (model)", t,
                          [&](const model::SppPencil& p, const model::SppPencil* parent, model::SppChunkStats* st) {
                            return model::EncodeSppChunk(p, parent, m->has_depth(), warp, 19, st, 0, 0, t);
                          });
      if (!r.ok()) return std::fprintf(stderr, "%s\n", r.status().ToString().c_str()), 1;
      (warp ? target_warp : target_plain).push_back(r->point);
      target_info.push_back(*r);
    }
  curves.push_back(target_warp);
  curves.push_back(target_plain);
  curves.push_back(near_warp);
  curves.push_back(near);
  curves.push_back(nl);
  curves.push_back(j444);
  curves.push_back(ours);
  curves.push_back(webp);
  curves.push_back(jpeg);

  std::printf("| codec | quality | colour bytes | ratio vs raw | PSNR covered (dB) |\n|---|---|---|---|---|\n");
  for (const auto& c : curves)
    for (const auto& p : c)
      std::printf("| %s | %d | %llu | %.1f:1 | %s |\n", p.codec.c_str(), p.quality, (unsigned long long)p.bytes,
                  double(raw) / p.bytes, std::isfinite(p.psnr) ? std::to_string(p.psnr).substr(0, 5).c_str() : "lossless");
  std::printf("\n| codec | bytes at 38 dB | ratio | bytes at 40 dB | ratio |\n|---|---|---|---|---|\n");
  for (size_t ci = 1; ci < curves.size(); ++ci) {
    double b38 = BytesAt(curves[ci], 38), b40 = BytesAt(curves[ci], 40);
    auto cell = [&](double b) {
      char s[64];
      if (b < 0) std::snprintf(s, sizeof s, "out of range | -");
      else std::snprintf(s, sizeof s, "%.0f | %.1f:1", b, raw / b);
      return std::string(s);
    };
    std::printf("| %s | %s | %s |\n", curves[ci][0].codec.c_str(), cell(b38).c_str(), cell(b40).c_str());
  }
  double s38 = BytesAt(near_warp, 38);
  if (s38 > 0) std::printf("\nours near-lossless + warp at 38 dB including the lossless stencil: %.0f bytes (%.1f:1)\n", s38 + stencil_bytes,
              s38 > 0 ? raw / (s38 + stencil_bytes) : 0.0);
  // The rate target as the model stores it: colour only and the whole chunk
  // payloads (colour + lossless stencil + lossless depth + chunk headers).
  std::printf("\n| rate target (dB) | warp | colour bytes | colour ratio | whole chunks bytes | whole ratio | PSNR covered | "
              "min image PSNR | layers per coding 0..6 |\n|---|---|---|---|---|---|---|---|---|\n");
  for (size_t i = 0; i < target_info.size(); ++i) {
    const auto& t = target_info[i];
    std::string codings;
    for (uint64_t c : t.codings) codings += (codings.empty() ? "" : "/") + std::to_string(c);
    std::printf("| %d | %s | %llu | %.1f:1 | %llu | %.1f:1 | %.2f | %.2f | %s |\n", t.point.quality,
                i % 2 == 0 ? "yes" : "no", (unsigned long long)t.point.bytes, double(raw) / t.point.bytes,
                (unsigned long long)t.chunks, double(raw) / t.chunks, t.point.psnr, t.min_image_psnr, codings.c_str());
  }
  std::printf("\n%.2f s\n", std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  return 0;
}

}  // namespace
}  // namespace lf

int main(int argc, char** argv) { return lf::Main(argc, argv); }
