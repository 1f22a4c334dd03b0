// VideoWriter: libavcodec in this process, or ffmpeg as a child process fed raw frames through a pipe.
#include "render/video.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <mutex>
#include <optional>
#include <string_view>
#include <utility>
#include <vector>

#include "render/detail/libav_encoder.hpp"

extern char** environ;

namespace cargotwin::render {
namespace {

// spawn argv[0] with stdin from in_fd (or /dev/null when < 0), stdout to /dev/null and stderr
// to err_path (or /dev/null when empty); 0 or an errno value
int spawn(const std::vector<std::string>& args, int in_fd, const std::string& err_path, pid_t* pid) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  if (in_fd >= 0) posix_spawn_file_actions_adddup2(&fa, in_fd, 0);
  else posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, err_path.empty() ? "/dev/null" : err_path.c_str(),
                                   O_WRONLY | O_CREAT | O_TRUNC, 0644);
  // its own process group: a Ctrl-C at the terminal (SIGINT to the foreground group) must not kill
  // ffmpeg under an interrupted run, which still closes the pipe and finishes its video
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);
  posix_spawnattr_setpgroup(&attr, 0);
  const int rc = posix_spawnp(pid, argv[0], &fa, &attr, argv.data(), environ);
  posix_spawnattr_destroy(&attr);
  posix_spawn_file_actions_destroy(&fa);
  return rc;
}

int wait_for(pid_t pid) {
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
}

// the last few lines of ffmpeg's log, for error messages
std::string log_tail(const std::string& path) {
  std::ifstream in(path);
  std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  if (s.size() > 600) s = "..." + s.substr(s.size() - 600);
  return s;
}

// write all bytes to a pipe without letting a closed reader raise SIGPIPE in this process
bool write_all(int fd, const std::uint8_t* data, size_t n) {
  sigset_t pipe_set, old;
  sigemptyset(&pipe_set);
  sigaddset(&pipe_set, SIGPIPE);
  pthread_sigmask(SIG_BLOCK, &pipe_set, &old);
  sigset_t pending;
  sigpending(&pending);
  const bool was_pending = sigismember(&pending, SIGPIPE) == 1;
  bool ok = true;
  while (n > 0) {
    const ssize_t w = ::write(fd, data, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      ok = false;
      break;
    }
    data += w;
    n -= static_cast<size_t>(w);
  }
  // swallow the SIGPIPE this write caused (not one that was already waiting)
  if (!ok && errno == EPIPE && !was_pending) {
    const timespec zero{0, 0};
    sigtimedwait(&pipe_set, nullptr, &zero);
  }
  pthread_sigmask(SIG_SETMASK, &old, nullptr);
  return ok;
}

std::uint8_t luma(int r, int g, int b) { return static_cast<std::uint8_t>(((66 * r + 129 * g + 25 * b + 128) >> 8) + 16); }
// the 2x2 block x of the row pair r0, r1 (RGB8): its four Y into y0, y1 and its Cb, Cr into u[x], v[x]
// (BT.601 limited range, the chroma of the block's mean), one conversion for the whole frame and the
// changed blocks alike
inline void block_to_yuv(const std::uint8_t* r0, const std::uint8_t* r1, int x, std::uint8_t* y0, std::uint8_t* y1, std::uint8_t* u,
                         std::uint8_t* v) {
  const int i = 6 * x;
  const int ar = r0[i], ag = r0[i + 1], ab = r0[i + 2], br = r0[i + 3], bg = r0[i + 4], bb = r0[i + 5];
  const int cr = r1[i], cg = r1[i + 1], cb = r1[i + 2], dr = r1[i + 3], dg = r1[i + 4], db = r1[i + 5];
  y0[2 * x] = luma(ar, ag, ab);
  y0[2 * x + 1] = luma(br, bg, bb);
  y1[2 * x] = luma(cr, cg, cb);
  y1[2 * x + 1] = luma(dr, dg, db);
  const int r = (ar + br + cr + dr + 2) >> 2, g = (ag + bg + cg + dg + 2) >> 2, b = (ab + bb + cb + db + 2) >> 2;
  u[x] = static_cast<std::uint8_t>(((-38 * r - 74 * g + 112 * b + 128) >> 8) + 128);
  v[x] = static_cast<std::uint8_t>(((112 * r - 94 * g - 18 * b + 128) >> 8) + 128);
}
// img with a black column and/or row added to make both sizes even (the program's pad filter did
// the same: black, right and bottom)
Image padded_even(const Image& img) {
  Image out;
  out.width = img.width + (img.width & 1);
  out.height = img.height + (img.height & 1);
  out.rgb.assign(static_cast<size_t>(out.width) * out.height * 3, 0);
  for (int y = 0; y < img.height; ++y)
    std::memcpy(&out.rgb[static_cast<size_t>(y) * out.width * 3], &img.rgb[static_cast<size_t>(y) * img.width * 3], static_cast<size_t>(img.width) * 3);
  return out;
}
// the encoder `automatic` stands for: the environment's CARGOTWIN_VIDEO_ENCODER (library, program;
// unset or automatic: either, the library first), any other choice as it is; nullopt when the
// variable holds something else
std::optional<VideoEncoder> resolve(VideoEncoder asked) {
  if (asked != VideoEncoder::automatic) return asked;
  const char* env = std::getenv("CARGOTWIN_VIDEO_ENCODER");
  const std::string_view e = env ? env : "";
  if (e.empty() || e == "automatic") return VideoEncoder::automatic;
  if (e == "library") return VideoEncoder::library;
  if (e == "program") return VideoEncoder::program;
  return std::nullopt;
}
}  // namespace

// BT.601, limited range (Y 16..235, Cb/Cr 16..240), what ffmpeg assumes for yuv420p without other
// tags and what its rgb24 conversion made: Y per pixel, Cb and Cr from the mean of each 2x2 block.
// Integer weights in 1/256 (the classic 66/129/25 set); sizes must be even.
void to_yuv420p(const Image& img, std::vector<std::uint8_t>& out) {
  const int w = img.width, h = img.height;
  out.resize(static_cast<size_t>(w) * h * 3 / 2);
  std::uint8_t* Y = out.data();
  std::uint8_t* U = Y + static_cast<size_t>(w) * h;
  std::uint8_t* V = U + static_cast<size_t>(w / 2) * (h / 2);
  const std::uint8_t* px = img.rgb.data();
  // one pass over each pair of rows: the four Y of a 2x2 block and its Cb, Cr from the same loads
  for (int y = 0; y < h / 2; ++y) {
    const std::uint8_t* r0 = px + static_cast<size_t>(2 * y) * w * 3;
    const std::uint8_t* r1 = r0 + static_cast<size_t>(w) * 3;
    std::uint8_t* y0 = Y + static_cast<size_t>(2 * y) * w;
    std::uint8_t* y1 = y0 + w;
    std::uint8_t* ur = U + static_cast<size_t>(y) * (w / 2);
    std::uint8_t* vr = V + static_cast<size_t>(y) * (w / 2);
    for (int x = 0; x < w / 2; ++x) block_to_yuv(r0, r1, x, y0, y1, ur, vr);
  }
}

const std::vector<std::uint8_t>& Yuv420pSequence::convert(const Image& img) {
  const int w = img.width, h = img.height;
  if (last_.width != w || last_.height != h || yuv_.empty()) {
    to_yuv420p(img, yuv_);
    last_ = img;
    return yuv_;
  }
  std::uint8_t* Y = yuv_.data();
  std::uint8_t* U = Y + static_cast<size_t>(w) * h;
  std::uint8_t* V = U + static_cast<size_t>(w / 2) * (h / 2);
  const size_t row = static_cast<size_t>(w) * 3;
  for (int y = 0; y < h / 2; ++y) {
    // the span of pixels where either row of the pair differs from the last frame
    int lo = w, hi = -1;
    for (int k = 0; k < 2; ++k) {
      const std::uint8_t* a = &img.rgb[(2 * static_cast<size_t>(y) + k) * row];
      const std::uint8_t* b = &last_.rgb[(2 * static_cast<size_t>(y) + k) * row];
      if (std::memcmp(a, b, row) == 0) continue;
      size_t i = 0, j = row;
      while (a[i] == b[i]) ++i;
      while (a[j - 1] == b[j - 1]) --j;
      lo = std::min(lo, static_cast<int>(i / 3)), hi = std::max(hi, static_cast<int>((j - 1) / 3));
    }
    if (hi < 0) continue;
    const int x0 = lo / 2, x1 = hi / 2 + 1;  // 2x2 blocks [x0, x1)
    const std::uint8_t* r0 = &img.rgb[2 * static_cast<size_t>(y) * row];
    const std::uint8_t* r1 = r0 + row;
    std::uint8_t* y0 = Y + static_cast<size_t>(2 * y) * w;
    std::uint8_t* y1 = y0 + w;
    std::uint8_t* ur = U + static_cast<size_t>(y) * (w / 2);
    std::uint8_t* vr = V + static_cast<size_t>(y) * (w / 2);
    for (int x = x0; x < x1; ++x) block_to_yuv(r0, r1, x, y0, y1, ur, vr);
    for (int k = 0; k < 2; ++k)
      std::memcpy(&last_.rgb[(2 * static_cast<size_t>(y) + k) * row + 6 * static_cast<size_t>(x0)],
                  &img.rgb[(2 * static_cast<size_t>(y) + k) * row + 6 * static_cast<size_t>(x0)], 6 * static_cast<size_t>(x1 - x0));
  }
  return yuv_;
}

VideoWriter::VideoWriter() = default;

VideoWriter::~VideoWriter() {
  if (is_open()) close();
}

bool VideoWriter::library_available(std::string* why) { return detail::load_libav(why); }

bool VideoWriter::available(const VideoOptions& opts) {
  const auto enc = resolve(opts.encoder);
  if (!enc) return true;  // open() says what is wrong with the variable
  if (*enc != VideoEncoder::program && library_available()) return true;
  return *enc != VideoEncoder::library && ffmpeg_available(opts.ffmpeg);
}

bool VideoWriter::fail(const std::string& why) {
  error_ = why;
  return false;
}

int VideoWriter::wait_child() {
  const int st = pid_ > 0 ? wait_for(pid_) : -1;
  pid_ = -1;
  return st;
}

bool VideoWriter::ffmpeg_available(const std::string& ffmpeg) {
  static std::mutex mu;
  static std::map<std::pair<std::string, std::string>, bool> known;  // (program, PATH) -> answer
  const char* path_env = std::getenv("PATH");
  const auto key = std::make_pair(ffmpeg, std::string(path_env ? path_env : ""));
  std::lock_guard lock(mu);
  if (const auto it = known.find(key); it != known.end()) return it->second;
  pid_t pid = -1;
  const bool ok = spawn({ffmpeg, "-hide_banner", "-version"}, -1, "", &pid) == 0 && wait_for(pid) == 0;
  known.emplace(key, ok);
  return ok;
}

bool VideoWriter::open(const std::string& path, int width, int height, const VideoOptions& opts) {
  if (is_open()) abort();
  error_.clear();
  frames_ = 0;
  seq_ = {};
  if (width <= 0 || height <= 0) return fail("video size " + std::to_string(width) + "x" + std::to_string(height) + " must be positive");
  if (opts.fps <= 0) return fail("video fps = " + std::to_string(opts.fps) + " must be > 0");
  if (opts.threads < 0) return fail("video threads = " + std::to_string(opts.threads) + " must be >= 0 (0: ffmpeg's choice)");
  path_ = path;
  width_ = enc_w_ = width;
  height_ = enc_h_ = height;
  const std::filesystem::path p(path);
  tmp_ = (p.parent_path() / ("." + p.filename().string() + ".part.mp4")).string();
  log_.clear();

  const auto resolved = resolve(opts.encoder);
  if (!resolved)
    return fail("CARGOTWIN_VIDEO_ENCODER = '" + std::string(std::getenv("CARGOTWIN_VIDEO_ENCODER")) +
                "': allowed are library, program and automatic");
  const VideoEncoder enc_choice = *resolved;
  std::string lib_why;
  if (enc_choice != VideoEncoder::program && library_available(&lib_why)) {
    // in this process: yuv420p of the size padded to even
    yuv_ = true;
    enc_w_ = width + (width & 1);
    enc_h_ = height + (height & 1);
    auto enc = std::make_unique<detail::LibavEncoder>();
    std::string why;
    if (!enc->open(tmp_, enc_w_, enc_h_, opts.fps, opts.crf, opts.preset, opts.threads, &why)) {
      enc.reset();
      std::error_code ec;
      std::filesystem::remove(tmp_, ec);
      return fail("cannot start the video '" + path + "': " + why);
    }
    lib_ = std::move(enc);
    return true;
  }
  if (enc_choice == VideoEncoder::library) return fail("the in-process video encoder is not available: " + lib_why);
  log_ = path + ".log";

  // raw frames in on stdin at the given rate, H.264 yuv420p MP4 out, no audio; +faststart puts
  // the index first so the file plays while it is still being copied. Even sizes go down the pipe
  // already in yuv420p (converted here, see to_yuv420p): ffmpeg's own rgb24 -> yuv420p conversion
  // cost it about 4 ms a frame at 1280x720, a third of what it spent per frame, and the pipe
  // carries half the bytes. Odd sizes go as rgb24 and ffmpeg pads them.
  yuv_ = width % 2 == 0 && height % 2 == 0;
  std::vector<std::string> args = {opts.ffmpeg, "-hide_banner", "-loglevel", "error", "-y", "-f", "rawvideo",
                                   "-pix_fmt", yuv_ ? "yuv420p" : "rgb24", "-s", std::to_string(width) + "x" + std::to_string(height),
                                   "-framerate", std::to_string(opts.fps), "-i", "pipe:0", "-an"};
  // yuv420p needs even sizes: pad odd ones by a pixel
  if (width % 2 || height % 2) args.insert(args.end(), {"-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"});
  args.insert(args.end(), {"-c:v", "libx264", "-preset", opts.preset, "-crf", std::to_string(opts.crf)});
  if (opts.threads > 0) args.insert(args.end(), {"-threads", std::to_string(opts.threads)});
  args.insert(args.end(), {"-pix_fmt",
                           "yuv420p", "-r", std::to_string(opts.fps), "-movflags", "+faststart", "-f", "mp4", tmp_});

  // the pipe's ends close on exec, so the child holds only its stdin copy and ffmpeg sees EOF
  // as soon as close() shuts the write end
  int fds[2];
  if (pipe2(fds, O_CLOEXEC) != 0) return fail(std::string("cannot make a pipe for ffmpeg: ") + std::strerror(errno));
  const int rc = spawn(args, fds[0], log_, &pid_);
  ::close(fds[0]);
  if (rc != 0) {
    ::close(fds[1]);
    pid_ = -1;
    std::remove(log_.c_str());
    if (rc == ENOENT)
      return fail("cannot start '" + opts.ffmpeg + "': not found in PATH (install it: apt-get install ffmpeg)");
    return fail("cannot start '" + opts.ffmpeg + "': " + std::strerror(rc));
  }
  fd_ = fds[1];
  // a frame in one pipe buffer, where the system allows it (Linux: 1 MiB by default): fewer
  // wake-ups of ffmpeg and of the writer per frame than with the default 64 KiB
  fcntl(fd_, F_SETPIPE_SZ, 1 << 20);
  return true;
}

bool VideoWriter::convert(const Image& frame, std::vector<std::uint8_t>& out, Yuv420pSequence* seq) const {
  if (frame.width != width_ || frame.height != height_) {
    out.clear();
    return false;
  }
  // odd sizes padded to even for the library (the program pads them itself, from rgb24)
  std::optional<Image> padded;
  if (enc_w_ != width_ || enc_h_ != height_) padded = padded_even(frame);
  const Image& img = padded ? *padded : frame;
  // out's storage is reused when it has the size (to_yuv420p writes every byte)
  if (yuv_ && seq) {
    const std::vector<std::uint8_t>& y = seq->convert(img);
    out.assign(y.begin(), y.end());
  } else if (yuv_) {
    to_yuv420p(img, out);
  } else {
    out.assign(img.rgb.begin(), img.rgb.end());
  }
  return true;
}

bool VideoWriter::write(const Image& frame) {
  if (!is_open()) return fail("write on a video that is not open");
  if (frame.width != width_ || frame.height != height_)
    return fail("frame " + std::to_string(frame.width) + "x" + std::to_string(frame.height) + " does not match the video's " +
                std::to_string(width_) + "x" + std::to_string(height_));
  // frames come in their order here: only the blocks that changed are converted again
  if (enc_w_ != width_ || enc_h_ != height_) return write_converted(seq_.convert(padded_even(frame)));
  return write_converted(yuv_ ? seq_.convert(frame) : frame.rgb);
}

bool VideoWriter::write_converted(const std::vector<std::uint8_t>& bytes) {
  if (!is_open()) return fail("write on a video that is not open");
  const size_t want = static_cast<size_t>(enc_w_) * enc_h_ * (yuv_ ? 3 : 6) / 2;
  if (bytes.size() != want)
    return fail("a converted frame of " + std::to_string(bytes.size()) + " bytes does not match the video's " +
                std::to_string(width_) + "x" + std::to_string(height_) + " (" + std::to_string(want) + " bytes)");
  if (lib_) {
    std::string why;
    if (!lib_->write(bytes.data(), &why)) {
      abort();
      return fail("the video encoder stopped taking frames: " + why);
    }
    ++frames_;
    return true;
  }
  if (!write_all(fd_, bytes.data(), bytes.size())) {
    // ffmpeg has gone: collect its exit and its last words, then clean up
    const std::string why = std::strerror(errno);
    ::close(fd_);
    fd_ = -1;
    const int status = wait_child();
    const std::string tail = log_tail(log_);
    abort();
    return fail("ffmpeg stopped taking frames (" + why + ", exit status " + std::to_string(status) + ")" +
                (tail.empty() ? "" : ": " + tail));
  }
  ++frames_;
  return true;
}

// EOF to ffmpeg, wait for it, and only on a clean exit move the file into place
bool VideoWriter::close() {
  if (!is_open()) return fail("close on a video that is not open");
  std::error_code ec;
  if (lib_) {
    std::string why;
    const bool ok = lib_->finish(&why);
    lib_.reset();
    if (!ok) {
      std::filesystem::remove(tmp_, ec);
      return fail("the video encoder failed writing '" + path_ + "': " + why);
    }
  } else {
    ::close(fd_);
    fd_ = -1;
    const int status = wait_child();
    if (status != 0) {
      const std::string tail = log_tail(log_);
      std::filesystem::remove(tmp_, ec);
      std::filesystem::remove(log_, ec);
      return fail("ffmpeg failed (exit status " + std::to_string(status) + ") writing '" + path_ + "'" +
                  (tail.empty() ? "" : ": " + tail));
    }
  }
  std::filesystem::rename(tmp_, path_, ec);
  if (ec) {
    std::filesystem::remove(tmp_, ec);
    return fail("cannot move the finished video to '" + path_ + "': " + ec.message());
  }
  if (!log_.empty()) std::filesystem::remove(log_, ec);
  return true;
}

// closing the pipe alone would make ffmpeg finish the file: stop it, then remove what it wrote
void VideoWriter::abort() {
  lib_.reset();
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  if (pid_ > 0) {
    kill(pid_, SIGTERM);
    wait_child();
  }
  std::error_code ec;
  if (!tmp_.empty()) std::filesystem::remove(tmp_, ec);
  if (!log_.empty()) std::filesystem::remove(log_, ec);
}

}  // namespace cargotwin::render
