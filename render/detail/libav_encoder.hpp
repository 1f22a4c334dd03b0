#pragma once
// Private to render/ (VideoWriter): H.264 in MP4 encoded in this process by libavcodec (libx264)
// and libavformat, found at run time (dlopen of the sonames the headers were built for) instead of
// linked. Linked, they would load 130-odd libraries into every process at start-up (~50 ms); the
// ffmpeg program loads 215 and relinks them for every video (~0.15 s of CPU per short clip, and a
// pipe copy of every frame). A process that forks (a sweep's base) loads them once for all its
// children (VideoWriter::available, called by Media::prepare_fork's thread).
//
// Compiled for real only with CARGOTWIN_WITH_LIBAV (the libav*-dev headers found); otherwise
// load_libav says so and VideoWriter uses the ffmpeg program.
#include <cstdint>
#include <memory>
#include <string>

namespace cargotwin::render::detail {

// loads the libraries once per process and looks for the libx264 encoder; the answer (and why not)
// is kept. Thread-safe.
bool load_libav(std::string* why);

class LibavEncoder {
 public:
  LibavEncoder();
  ~LibavEncoder();  // frees what is open; the file, if any, is the caller's to remove
  LibavEncoder(const LibavEncoder&) = delete;
  LibavEncoder& operator=(const LibavEncoder&) = delete;

  // an MP4 file at path for width x height (even) yuv420p frames at fps; x264 with preset, crf and
  // threads (0: libx264's choice by the machine's cores). false + why on failure
  bool open(const std::string& path, int width, int height, int fps, int crf, const std::string& preset, int threads, std::string* why);
  // one frame: width * height * 3 / 2 bytes, planar Y, Cb, Cr
  bool write(const std::uint8_t* yuv420p, std::string* why);
  // the encoder drained, the index written (at the front: faststart), the file closed
  bool finish(std::string* why);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cargotwin::render::detail
