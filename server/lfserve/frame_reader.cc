#include "server/lfserve/frame_reader.h"

#include <boost/asio.hpp>

namespace lf::serve {

namespace asio = boost::asio;

asio::awaitable<FrameReader::Result> FrameReader::Read(Transport& t, uint64_t* bytes_read,
                                                      const std::function<void()>& before_wait) {
  for (;;) {
    std::span<const uint8_t> frame;
    switch (decoder_.Next(&frame)) {
      case proto::FrameDecoder::Result::kFrame: {
        partial_since_.reset();
        StatusOr<proto::ClientMessage> m = proto::ParseClientMessage(frame, limits_);
        if (!m.ok()) co_return Result{Result::Kind::kBadMessage, {}, m.status()};
        if (decoder_.InPartialFrame()) partial_since_ = Clock::now();
        co_return Result{Result::Kind::kMessage, *std::move(m), Status::Ok()};
      }
      case proto::FrameDecoder::Result::kError:
        co_return Result{Result::Kind::kBadFrame, {}, decoder_.status()};
      case proto::FrameDecoder::Result::kNeedMore:
        break;
    }
    if (!decoder_.InPartialFrame()) {
      partial_since_.reset();
      decoder_.ShrinkIfIdle();
    }
    if (before_wait) before_wait();
    std::span<uint8_t> room = decoder_.Prepare(1);
    boost::system::error_code ec;
    size_t n = co_await t.ReadSome(asio::buffer(room.data(), room.size()), ec);
    if (n > 0) {
      decoder_.Commit(n);
      *bytes_read += n;
      if (!partial_since_) partial_since_ = Clock::now();
    }
    if (ec) {
      if (ec == asio::error::eof || ec == asio::ssl::error::stream_truncated) {
        co_return Result{Result::Kind::kClosed, {}, decoder_.Finish()};
      }
      co_return Result{Result::Kind::kIOError, {}, Status::IOError(ec.message())};
    }
  }
}

asio::awaitable<void> FrameReader::Drain(Transport& t) {
  uint8_t sink[512];
  for (;;) {
    boost::system::error_code ec;
    co_await t.ReadSome(asio::buffer(sink), ec);
    if (ec) co_return;
  }
}

}  // namespace lf::serve
