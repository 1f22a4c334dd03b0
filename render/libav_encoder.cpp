// LibavEncoder: libavformat + libavcodec (libx264) loaded with dlopen (render/detail/libav_encoder.hpp).
#include "render/detail/libav_encoder.hpp"

#if CARGOTWIN_WITH_LIBAV
extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/dict.h>
#include <libavutil/error.h>
#include <libavutil/frame.h>
#include <libavutil/log.h>
}
#include <dlfcn.h>

#include <cerrno>
#include <cstdarg>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <mutex>
#endif

namespace cargotwin::render::detail {

#if CARGOTWIN_WITH_LIBAV
namespace {

// every function called, X(library, name): the declarations come from the headers, the addresses
// from dlsym, so nothing here refers to a libav symbol at link time
#define CARGOTWIN_LIBAV_FUNCTIONS(X)                                                                            \
  X(util, av_frame_alloc) X(util, av_frame_free) X(util, av_frame_get_buffer) X(util, av_frame_make_writable) X(util, av_dict_set) X(util, av_dict_free)                      \
  X(util, av_strerror) X(util, av_log_set_callback) X(util, av_log_format_line2)                                  \
  X(codec, avcodec_find_encoder_by_name) X(codec, avcodec_alloc_context3) X(codec, avcodec_open2)                 \
  X(codec, avcodec_free_context) X(codec, avcodec_parameters_from_context) X(codec, avcodec_send_frame)          \
  X(codec, avcodec_receive_packet) X(codec, av_packet_alloc) X(codec, av_packet_free)                            \
  X(codec, av_packet_rescale_ts) X(codec, av_packet_unref)                                                       \
  X(format, avformat_alloc_output_context2) X(format, avformat_new_stream) X(format, avformat_write_header)       \
  X(format, av_interleaved_write_frame) X(format, av_write_trailer) X(format, avio_open) X(format, avio_closep)   \
  X(format, avformat_free_context)

struct Api {
#define CARGOTWIN_LIBAV_SLOT(lib, name) decltype(&::name) name = nullptr;
  CARGOTWIN_LIBAV_FUNCTIONS(CARGOTWIN_LIBAV_SLOT)
#undef CARGOTWIN_LIBAV_SLOT
};

std::mutex g_load_mu;
bool g_tried = false, g_ok = false;
std::string g_why;
Api g_api;

// libav's messages: errors kept (the last few hundred characters, for the caller's message), the
// rest dropped (left to the default, libx264's info lines would go to stderr)
std::mutex g_log_mu;
std::string g_log;
void on_log(void* avcl, int level, const char* fmt, va_list vl) {
  if (level > AV_LOG_ERROR) return;
  char line[512];
  int print_prefix = 1;
  g_api.av_log_format_line2(avcl, level, fmt, vl, line, sizeof line, &print_prefix);
  std::lock_guard lock(g_log_mu);
  g_log += line;
  if (g_log.size() > 600) g_log.erase(0, g_log.size() - 600);
}
std::string take_log() {
  std::lock_guard lock(g_log_mu);
  std::string s;
  s.swap(g_log);
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  return s;
}

std::string soname(const char* base, int major) { return std::string(base) + ".so." + std::to_string(major); }

std::string av_error(int rc) {
  char buf[256];
  if (g_api.av_strerror(rc, buf, sizeof buf) != 0) std::snprintf(buf, sizeof buf, "libav error %d", rc);
  std::string s = buf;
  if (const std::string log = take_log(); !log.empty()) s += ": " + log;
  return s;
}

}  // namespace

bool load_libav(std::string* why) {
  std::lock_guard lock(g_load_mu);
  if (!g_tried) {
    g_tried = true;
    // the sonames of the headers built against: another major version has another ABI
    const std::string names[3] = {soname("libavutil", LIBAVUTIL_VERSION_MAJOR), soname("libavcodec", LIBAVCODEC_VERSION_MAJOR),
                                  soname("libavformat", LIBAVFORMAT_VERSION_MAJOR)};
    void* h[3] = {};
    for (int i = 0; i < 3 && g_why.empty(); ++i) {
      // RTLD_LOCAL: their symbols stay out of the global namespace (every call goes through g_api);
      // never dlclosed: codec libraries are not made to be unloaded
      h[i] = dlopen(names[i].c_str(), RTLD_NOW | RTLD_LOCAL);
      if (!h[i]) {
        const char* e = dlerror();
        g_why = "cannot load " + names[i] + ": " + (e ? e : "unknown dlerror");
      }
    }
    void* const& util = h[0];
    void* const& codec = h[1];
    void* const& format = h[2];
    Api api;
#define CARGOTWIN_LIBAV_BIND(lib, name)                                                  \
  if (g_why.empty()) {                                                                   \
    dlerror();                                                                           \
    if (void* p = dlsym(lib, #name)) api.name = reinterpret_cast<decltype(api.name)>(p); \
    else g_why = std::string(#lib) + " library has no " #name;                           \
  }
    CARGOTWIN_LIBAV_FUNCTIONS(CARGOTWIN_LIBAV_BIND)
#undef CARGOTWIN_LIBAV_BIND
    (void)util, (void)codec, (void)format;
    if (g_why.empty()) {
      g_api = api;
      g_api.av_log_set_callback(on_log);
      if (!g_api.avcodec_find_encoder_by_name("libx264")) g_why = "this libavcodec has no libx264 encoder";
    }
    g_ok = g_why.empty();
  }
  if (!g_ok && why) *why = g_why;
  return g_ok;
}

struct LibavEncoder::Impl {
  AVFormatContext* fmt = nullptr;
  AVCodecContext* ctx = nullptr;
  AVStream* st = nullptr;
  AVFrame* frame = nullptr;
  AVPacket* pkt = nullptr;
  int width = 0, height = 0;
  std::int64_t pts = 0;
  bool header = false, io = false;

  ~Impl() {
    if (io) g_api.avio_closep(&fmt->pb);
    if (fmt) g_api.avformat_free_context(fmt);
    if (ctx) g_api.avcodec_free_context(&ctx);
    if (frame) g_api.av_frame_free(&frame);
    if (pkt) g_api.av_packet_free(&pkt);
  }
  // every packet the encoder has ready, into the file
  bool drain(std::string* why) {
    while (true) {
      const int rc = g_api.avcodec_receive_packet(ctx, pkt);
      if (rc == AVERROR(EAGAIN) || rc == AVERROR_EOF) return true;
      if (rc < 0) return *why = "encoding failed: " + av_error(rc), false;
      g_api.av_packet_rescale_ts(pkt, ctx->time_base, st->time_base);
      pkt->stream_index = st->index;
      const int wr = g_api.av_interleaved_write_frame(fmt, pkt);  // takes the packet's data
      if (wr < 0) return *why = "writing the video failed: " + av_error(wr), false;
    }
  }
};

LibavEncoder::LibavEncoder() = default;
LibavEncoder::~LibavEncoder() = default;

bool LibavEncoder::open(const std::string& path, int width, int height, int fps, int crf, const std::string& preset, int threads,
                        std::string* why) {
  impl_.reset();
  if (!load_libav(why)) return false;
  take_log();
  auto m = std::make_unique<Impl>();
  m->width = width;
  m->height = height;
  int rc = g_api.avformat_alloc_output_context2(&m->fmt, nullptr, "mp4", path.c_str());
  if (rc < 0 || !m->fmt) return *why = "no MP4 muxer: " + av_error(rc), false;
  const AVCodec* codec = g_api.avcodec_find_encoder_by_name("libx264");
  m->st = g_api.avformat_new_stream(m->fmt, nullptr);
  m->ctx = g_api.avcodec_alloc_context3(codec);
  m->frame = g_api.av_frame_alloc();
  m->pkt = g_api.av_packet_alloc();
  if (!m->st || !m->ctx || !m->frame || !m->pkt) return *why = "out of memory setting up the encoder", false;
  m->ctx->width = width;
  m->ctx->height = height;
  m->ctx->pix_fmt = AV_PIX_FMT_YUV420P;
  m->ctx->time_base = AVRational{1, fps};
  m->ctx->framerate = AVRational{fps, 1};
  m->ctx->thread_count = threads;
  if (m->fmt->oformat->flags & AVFMT_GLOBALHEADER) m->ctx->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  AVDictionary* copts = nullptr;
  g_api.av_dict_set(&copts, "preset", preset.c_str(), 0);
  g_api.av_dict_set(&copts, "crf", std::to_string(crf).c_str(), 0);
  rc = g_api.avcodec_open2(m->ctx, codec, &copts);
  g_api.av_dict_free(&copts);
  if (rc < 0) return *why = "cannot open the libx264 encoder (preset '" + preset + "', crf " + std::to_string(crf) + "): " + av_error(rc), false;
  rc = g_api.avcodec_parameters_from_context(m->st->codecpar, m->ctx);
  if (rc < 0) return *why = "cannot set up the video stream: " + av_error(rc), false;
  m->st->time_base = m->ctx->time_base;
  m->st->avg_frame_rate = m->ctx->framerate;
  rc = g_api.avio_open(&m->fmt->pb, path.c_str(), AVIO_FLAG_WRITE);
  if (rc < 0) return *why = "cannot write '" + path + "': " + av_error(rc), false;
  m->io = true;
  // the index at the front, so that the file plays while it is still being copied
  AVDictionary* mopts = nullptr;
  g_api.av_dict_set(&mopts, "movflags", "+faststart", 0);
  rc = g_api.avformat_write_header(m->fmt, &mopts);
  g_api.av_dict_free(&mopts);
  if (rc < 0) return *why = "cannot start the MP4 file: " + av_error(rc), false;
  m->header = true;
  // one reference-counted frame for the whole video: libavcodec would copy a frame that is not
  // into a fresh buffer each time (1.4 MB at 1280x720: ~350 page faults a frame)
  m->frame->format = AV_PIX_FMT_YUV420P;
  m->frame->width = width;
  m->frame->height = height;
  rc = g_api.av_frame_get_buffer(m->frame, 0);
  if (rc < 0) return *why = "cannot allocate a video frame: " + av_error(rc), false;
  impl_ = std::move(m);
  return true;
}

bool LibavEncoder::write(const std::uint8_t* yuv, std::string* why) {
  if (!impl_) return *why = "the encoder is not open", false;
  Impl& m = *impl_;
  // the encoder has let go of the last frame by now (x264 keeps copies): no copy is made here
  int rc = g_api.av_frame_make_writable(m.frame);
  if (rc < 0) return *why = "cannot reuse the video frame: " + av_error(rc), false;
  const std::uint8_t* src = yuv;
  for (int p = 0; p < 3; ++p) {
    const int w = p == 0 ? m.width : m.width / 2, h = p == 0 ? m.height : m.height / 2;
    for (int r = 0; r < h; ++r, src += w) std::memcpy(m.frame->data[p] + static_cast<std::ptrdiff_t>(r) * m.frame->linesize[p], src, static_cast<std::size_t>(w));
  }
  m.frame->pts = m.pts++;
  rc = g_api.avcodec_send_frame(m.ctx, m.frame);
  if (rc < 0) return *why = "encoding failed: " + av_error(rc), false;
  return m.drain(why);
}

bool LibavEncoder::finish(std::string* why) {
  if (!impl_) return *why = "the encoder is not open", false;
  Impl& m = *impl_;
  const int rc = g_api.avcodec_send_frame(m.ctx, nullptr);  // end of stream: the encoder flushes
  if (rc < 0) return *why = "encoding failed: " + av_error(rc), false;
  if (!m.drain(why)) return false;
  const int tr = g_api.av_write_trailer(m.fmt);
  if (tr < 0) return *why = "cannot finish the MP4 file: " + av_error(tr), false;
  m.io = false;
  const int cr = g_api.avio_closep(&m.fmt->pb);
  if (cr < 0) return *why = "cannot close the MP4 file: " + av_error(cr), false;
  impl_.reset();
  return true;
}

#else  // built without the libav headers: the ffmpeg program only

bool load_libav(std::string* why) {
  if (why) *why = "built without libavcodec/libavformat (their -dev packages were not found)";
  return false;
}
struct LibavEncoder::Impl {};
LibavEncoder::LibavEncoder() = default;
LibavEncoder::~LibavEncoder() = default;
bool LibavEncoder::open(const std::string&, int, int, int, int, const std::string&, int, std::string* why) { return load_libav(why); }
bool LibavEncoder::write(const std::uint8_t*, std::string* why) { return load_libav(why); }
bool LibavEncoder::finish(std::string* why) { return load_libav(why); }

#endif

}  // namespace cargotwin::render::detail
