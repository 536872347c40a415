// The daemon's adapter from pipeline events and link states to OpenIGTLink (STYLE: igtl/ knows
// neither core nor driver; this is where they meet). Per sensor:
//   during a stroke  TRANSFORM of the live provisional position (mm) and the rest tilt, at the
//                    configured rate;
//   at the STROKE    one TRANSFORM of the final displacement, then a STRING with the STROKE line;
//   between strokes  the final TRANSFORM again about once a second (clients that connect late);
// and a STATUS whenever the receiver's state changes. Time stamps are host wall-clock seconds:
// device time plus an offset fixed at the sensor's first sample after each connection.
#pragma once

#include <array>
#include <chrono>
#include <optional>
#include <string>

#include "zstar/core/types.hpp"
#include "zstar/driver/asio.hpp"
#include "zstar/driver/protocol.hpp"
#include "zstar/igtl/messages.hpp"

#include "igtl_server.hpp"

namespace zstar::daemon {

struct IgtlOutputOptions {
    /// Device names; "{sensor}" becomes the sensor index. Each must give 1-20 printable ASCII
    /// characters (OpenIGTLink's device-name field).
    std::string tool_name = "Pointer{sensor}ToReference";
    std::string stroke_name = "Pointer{sensor}Stroke";
    double rate_hz = 0;  ///< TRANSFORMs per second during a stroke; 0: every live position
    std::chrono::milliseconds resend_interval{1000};
};

/// Single-threaded, on the service's executor.
class IgtlOutput {
public:
    IgtlOutput(boost::asio::any_io_executor executor,
               IgtlServer& server,
               IgtlOutputOptions options);

    void start();  ///< the once-a-second re-send
    void stop();

    void on_event(const core::Event& event);
    /// After a StrokeEnded: the final TRANSFORM, then the STRING carrying `stroke_line`.
    void on_stroke(const core::StrokeResult& result, const std::string& stroke_line);
    /// The receiver's link state (STATUS on change).
    void on_link(driver::LinkState state, bool connected);
    /// A new connection restarts the device clock: fix the time offsets again.
    void on_connected();

private:
    struct SensorState {
        std::optional<double> offset_s;  ///< host = device + offset
        bool in_stroke = false;          ///< a stroke is live (pressed, not yet measured)
        double last_sent_t = -1e300;
        /// The rest tilt (rotation only) of the live stroke and of the one before it: a stroke
        /// may be measured after the next one has started (the thesis method solves at the
        /// next press), and its final TRANSFORM keeps its own tilt.
        std::uint32_t live_stroke = 0;
        igtl::Pose live_attitude;
        std::uint32_t previous_stroke = 0;
        igtl::Pose previous_attitude;
        std::uint32_t measured_stroke = 0;  ///< the last one whose STROKE went out
        std::optional<igtl::Pose> held;
        igtl::Timestamp held_ts;
        std::string tool;
        std::string stroke;
    };

    SensorState& sensor(unsigned index);
    void enter_stroke(SensorState& s, std::uint32_t stroke);
    igtl::Timestamp host_time(SensorState& s, double device_t);
    void arm_resend();

    boost::asio::any_io_executor executor_;
    IgtlServer& server_;
    IgtlOutputOptions options_;
    boost::asio::steady_timer resend_timer_;
    std::array<SensorState, IgtlServer::kMaxTools> sensors_{};
    std::optional<igtl::StatusCode> last_code_;
    std::string last_message_;
    bool stopped_ = false;
};

}  // namespace zstar::daemon
