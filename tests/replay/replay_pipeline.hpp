// The replay suites' one way through the receive chain, as zstar-replay --no-path takes it:
// decode the bytes, feed the pipeline, flush it at the end.
#pragma once

#include "zstar/core/pipeline.hpp"
#include "zstar/driver/capture.hpp"
#include "zstar/driver/capture_decoder.hpp"

#include "adapters.hpp"

namespace zstar::test {

/// Runs `capture` through a pipeline of `method` that emits strokes only (no samples, positions
/// or paths), every event to `sink`; the decoder's counters.
inline driver::DecoderStats replay_strokes(const driver::Capture& capture,
                                           core::Method method,
                                           bool mode16,
                                           core::EventSink& sink) {
    core::PipelineConfig pc;
    pc.method = method;
    pc.emit_samples = false;
    pc.emit_positions = false;
    pc.emit_path = false;
    core::Pipeline pipeline(pc);
    daemon::PipelineFeeder feed(pipeline, sink);
    driver::ReceiverConfig rc;
    rc.mode16 = mode16;
    driver::CaptureDecoder decoder(rc);
    decoder.decode(capture, feed);
    pipeline.flush(sink);
    return decoder.decoder_stats();
}

}  // namespace zstar::test
