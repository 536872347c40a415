// USB discovery with libusb (the only file that includes libusb.h) and the sysfs tty mapping.
#include "zstar/driver/usb_locator.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <tuple>
#include <utility>
#include <vector>

#include <sys/time.h>

#include <libusb-1.0/libusb.h>

#include "zstar/driver/error.hpp"

namespace zstar::driver {
namespace {

// --- libusb error translation (librealsense's libusb_status_to_rs, in one place) --------------

struct UsbStatus {
    const char* what;  ///< short description, independent of libusb's locale
    std::errc condition;
    bool has_condition;
};

/// The one switch over libusb return codes.
UsbStatus translate(int code) noexcept {
    switch (code) {
        case LIBUSB_SUCCESS:
            return {"success", std::errc{}, false};
        case LIBUSB_ERROR_IO:
            return {"input/output error", std::errc::io_error, true};
        case LIBUSB_ERROR_INVALID_PARAM:
            return {"invalid parameter", std::errc::invalid_argument, true};
        case LIBUSB_ERROR_ACCESS:
            return {"access denied (insufficient permissions)", std::errc::permission_denied, true};
        case LIBUSB_ERROR_NO_DEVICE:
            return {
                "no such device (it may have been disconnected)", std::errc::no_such_device, true};
        case LIBUSB_ERROR_NOT_FOUND:
            return {"entity not found", std::errc::no_such_file_or_directory, true};
        case LIBUSB_ERROR_BUSY:
            return {"resource busy", std::errc::device_or_resource_busy, true};
        case LIBUSB_ERROR_TIMEOUT:
            return {"operation timed out", std::errc::timed_out, true};
        case LIBUSB_ERROR_OVERFLOW:
            return {"overflow", std::errc::value_too_large, true};
        case LIBUSB_ERROR_PIPE:
            return {"pipe error", std::errc::broken_pipe, true};
        case LIBUSB_ERROR_INTERRUPTED:
            return {"system call interrupted", std::errc::interrupted, true};
        case LIBUSB_ERROR_NO_MEM:
            return {"insufficient memory", std::errc::not_enough_memory, true};
        case LIBUSB_ERROR_NOT_SUPPORTED:
            return {"operation not supported or unimplemented on this platform",
                    std::errc::operation_not_supported,
                    true};
        case LIBUSB_ERROR_OTHER:
            return {"other error", std::errc{}, false};
        default:
            return {nullptr, std::errc{}, false};
    }
}

class UsbCategory final : public std::error_category {
public:
    [[nodiscard]] const char* name() const noexcept override { return "libusb"; }

    [[nodiscard]] std::string message(int value) const override {
        const UsbStatus status = translate(value);
        if (status.what == nullptr) {
            return "unknown libusb error " + std::to_string(value);
        }
        // libusb_strerror follows libusb_setlocale(); the name is stable and greppable.
        return std::string(libusb_strerror(value)) + " (" + libusb_error_name(value) + ")";
    }

    [[nodiscard]] std::error_condition default_error_condition(int value) const noexcept override {
        const UsbStatus status = translate(value);
        if (status.has_condition) {
            return std::make_error_condition(status.condition);
        }
        return {value, *this};
    }
};

std::error_code usb_error(int rc) noexcept {
    return {rc, usb_category()};
}

// --- RAII for libusb objects ------------------------------------------------------------------

struct ContextDeleter {
    void operator()(libusb_context* ctx) const noexcept { libusb_exit(ctx); }
};
using ContextPtr = std::unique_ptr<libusb_context, ContextDeleter>;

struct DeviceListDeleter {
    void operator()(libusb_device** list) const noexcept { libusb_free_device_list(list, 1); }
};
using DeviceListPtr = std::unique_ptr<libusb_device*, DeviceListDeleter>;

struct HandleDeleter {
    void operator()(libusb_device_handle* handle) const noexcept { libusb_close(handle); }
};
using HandlePtr = std::unique_ptr<libusb_device_handle, HandleDeleter>;

ContextPtr make_context(std::error_code& ec) noexcept {
    libusb_context* raw = nullptr;
    if (const int rc = libusb_init(&raw); rc != LIBUSB_SUCCESS) {
        ec = usb_error(rc);
        return nullptr;
    }
    return ContextPtr(raw);
}

// --- sysfs helpers ----------------------------------------------------------------------------

/// First line of a sysfs attribute without its newline, or nullopt if it cannot be read.
std::optional<std::string> read_attribute(const std::filesystem::path& path) {
    std::ifstream in(path);
    if (!in.is_open()) {
        return std::nullopt;
    }
    std::string line;
    if (!std::getline(in, line) && !in.eof()) {
        return std::nullopt;
    }
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) {
        line.pop_back();
    }
    return line;
}

bool starts_with(std::string_view s, std::string_view prefix) noexcept {
    return s.substr(0, prefix.size()) == prefix;
}

/// cdc_acm puts the tty under one of the device's interfaces: <dev>/<port>:<cfg>.<if>/tty/ttyACMn
/// (and, on old kernels, <dev>/<port>:<cfg>.<if>/tty:ttyACMn). The interface directories are
/// also linked from /sys/bus/usb/devices, which is where we look. Returns "/dev/<name>".
std::string find_tty(const std::string& sysfs_root, const std::string& port_path) {
    if (port_path.empty()) {
        return {};
    }
    const std::filesystem::path devices = std::filesystem::path(sysfs_root) / "bus/usb/devices";
    const std::string prefix = port_path + ":";
    std::vector<std::string> interfaces;
    std::error_code ec;
    for (std::filesystem::directory_iterator it(devices, ec), end; !ec && it != end;
         it.increment(ec)) {
        std::string name = it->path().filename().string();
        if (starts_with(name, prefix)) {
            interfaces.push_back(std::move(name));
        }
    }
    std::sort(interfaces.begin(), interfaces.end());  // interface 0 (the CDC comm one) first

    for (const std::string& intf : interfaces) {
        std::vector<std::string> ttys;
        std::error_code dir_ec;
        const std::filesystem::path intf_dir = devices / intf;
        for (std::filesystem::directory_iterator it(intf_dir / "tty", dir_ec), end;
             !dir_ec && it != end;
             it.increment(dir_ec)) {
            ttys.push_back(it->path().filename().string());
        }
        std::error_code legacy_ec;
        for (std::filesystem::directory_iterator it(intf_dir, legacy_ec), end;
             !legacy_ec && it != end;
             it.increment(legacy_ec)) {
            const std::string name = it->path().filename().string();
            if (starts_with(name, "tty:")) {
                ttys.push_back(name.substr(4));
            }
        }
        std::sort(ttys.begin(), ttys.end());
        for (const std::string& tty : ttys) {
            if (!tty.empty() && tty.find('/') == std::string::npos) {
                return "/dev/" + tty;
            }
        }
    }
    return {};
}

/// The serial number string through the device itself. Opening usbfs is intrusive (it needs
/// write access to /dev/bus/usb and wakes a suspended device), so this is only the fallback for
/// when sysfs has no `serial` attribute.
std::string read_serial_via_libusb(libusb_device* dev, std::uint8_t string_index) {
    if (string_index == 0) {
        return {};
    }
    libusb_device_handle* raw = nullptr;
    if (libusb_open(dev, &raw) != LIBUSB_SUCCESS) {
        return {};  // typically LIBUSB_ERROR_ACCESS for a non-root daemon
    }
    const HandlePtr handle(raw);
    std::array<unsigned char, 256> buf{};
    const int n = libusb_get_string_descriptor_ascii(
        handle.get(), string_index, buf.data(), static_cast<int>(buf.size()));
    if (n <= 0) {
        return {};
    }
    return {buf.begin(), buf.begin() + n};
}

struct Found {
    std::uint8_t bus = 0;
    std::vector<std::uint8_t> ports;
    std::uint8_t address = 0;
    UsbReceiverInfo info;
};

bool matches_product(const std::vector<std::uint16_t>& product_ids, std::uint16_t pid) noexcept {
    return std::find(product_ids.begin(), product_ids.end(), pid) != product_ids.end();
}

// --- hot-plug ---------------------------------------------------------------------------------

constexpr auto kEventPollInterval = std::chrono::milliseconds(100);

}  // namespace

const std::error_category& usb_category() noexcept {
    static const UsbCategory kCategory;
    return kCategory;
}

std::vector<UsbReceiverInfo> enumerate_usb_receivers(const UsbMatch& match, std::error_code& ec) {
    ec.clear();
    // A fresh context per scan: libusb's Linux backend builds its device list at init and then
    // only updates it from hot-plug events, so a long-lived context could be stale. A scan runs
    // once per (re)connect, so the cost does not matter.
    const ContextPtr ctx = make_context(ec);
    if (!ctx) {
        return {};
    }
    libusb_device** raw_list = nullptr;
    const ssize_t count = libusb_get_device_list(ctx.get(), &raw_list);
    if (count < 0) {
        ec = usb_error(static_cast<int>(count));
        return {};
    }
    const DeviceListPtr list(raw_list);

    std::vector<Found> found;
    for (ssize_t i = 0; i < count; ++i) {
        libusb_device* dev = raw_list[i];
        libusb_device_descriptor desc{};
        if (libusb_get_device_descriptor(dev, &desc) != LIBUSB_SUCCESS) {
            continue;  // cannot happen on Linux (cached); skip rather than fail the scan
        }
        if (desc.idVendor != match.vendor_id ||
            !matches_product(match.product_ids, desc.idProduct)) {
            continue;
        }
        Found f;
        f.bus = libusb_get_bus_number(dev);
        f.address = libusb_get_device_address(dev);
        std::array<std::uint8_t, 8> ports{};  // USB allows 7 tiers below the root
        const int depth =
            libusb_get_port_numbers(dev, ports.data(), static_cast<int>(ports.size()));
        if (depth > 0) {
            f.ports.assign(ports.begin(), ports.begin() + depth);
        }

        UsbReceiverInfo& info = f.info;
        info.vendor_id = desc.idVendor;
        info.product_id = desc.idProduct;
        info.bus = f.bus;
        if (!f.ports.empty()) {
            info.port_path = std::to_string(f.bus) + "-";
            for (std::size_t p = 0; p < f.ports.size(); ++p) {
                info.port_path += (p == 0 ? "" : ".") + std::to_string(f.ports[p]);
            }
            info.sysfs_path = match.sysfs_root + "/bus/usb/devices/" + info.port_path;
            // sysfs first: the kernel cached the string at enumeration, no device I/O needed.
            if (auto serial = read_attribute(info.sysfs_path + "/serial")) {
                info.serial = std::move(*serial);
            }
            info.tty = find_tty(match.sysfs_root, info.port_path);
        }
        if (info.serial.empty()) {
            info.serial = read_serial_via_libusb(dev, desc.iSerialNumber);
        }
        if (!match.serial.empty() && info.serial != match.serial) {
            continue;
        }
        found.push_back(std::move(f));
    }

    std::sort(found.begin(), found.end(), [](const Found& a, const Found& b) {
        return std::tie(a.bus, a.ports, a.address) < std::tie(b.bus, b.ports, b.address);
    });
    std::vector<UsbReceiverInfo> out;
    out.reserve(found.size());
    for (Found& f : found) {
        out.push_back(std::move(f.info));
    }
    return out;
}

struct UsbLocator::Impl {
    ContextPtr ctx;
    libusb_hotplug_callback_handle handle = 0;
    bool registered = false;
    std::atomic<bool> stop{false};
    std::thread thread;
    std::function<void()> on_arrival;
    std::vector<std::uint16_t> product_ids;

    Impl() = default;
    Impl(const Impl&) = delete;
    Impl& operator=(const Impl&) = delete;
    ~Impl() { shutdown(); }

    void shutdown() noexcept {
        stop.store(true);
        if (registered) {
            // Deregistering also wakes the event thread out of its wait.
            libusb_hotplug_deregister_callback(ctx.get(), handle);
            registered = false;
        }
        if (thread.joinable()) {
            thread.join();
        }
        ctx.reset();  // libusb_exit after the last libusb call on this context
        on_arrival = nullptr;
    }

    void run() noexcept {
        while (!stop.load()) {
            timeval tv{};
            tv.tv_usec = static_cast<suseconds_t>(
                std::chrono::duration_cast<std::chrono::microseconds>(kEventPollInterval).count());
            const int rc = libusb_handle_events_timeout_completed(ctx.get(), &tv, nullptr);
            if (rc != LIBUSB_SUCCESS && rc != LIBUSB_ERROR_INTERRUPTED && !stop.load()) {
                // Nothing to report to (no logging here); never spin on a persistent error.
                std::this_thread::sleep_for(kEventPollInterval);
            }
        }
    }

    /// Runs on the event thread inside libusb_handle_events. The hot-plug docs allow only
    /// non-blocking calls here (no libusb_open, no transfers, no handle_events):
    /// libusb_get_device_descriptor is explicitly permitted. libusb may report one arrival
    /// twice, and the tty may not exist yet (cdc_acm binds after the arrival event), so this is
    /// only a wake-up: the caller rescans, with backoff.
    static int LIBUSB_CALL on_event(libusb_context* /*ctx*/,
                                    libusb_device* dev,
                                    libusb_hotplug_event event,
                                    void* user_data) {
        auto* self = static_cast<Impl*>(user_data);
        if (event != LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED || self->stop.load()) {
            return 0;
        }
        libusb_device_descriptor desc{};
        if (libusb_get_device_descriptor(dev, &desc) != LIBUSB_SUCCESS ||
            !matches_product(self->product_ids, desc.idProduct)) {
            return 0;
        }
        try {
            if (self->on_arrival) {
                self->on_arrival();
            }
        } catch (...) {  // NOLINT(bugprone-empty-catch): must not unwind through libusb (C)
        }
        return 0;  // stay registered
    }
};

UsbLocator::UsbLocator(UsbMatch match)
    : match_(std::move(match))
    , impl_(std::make_unique<Impl>()) {}

UsbLocator::~UsbLocator() = default;

std::string UsbLocator::find_port(std::error_code& ec) {
    std::vector<UsbReceiverInfo> receivers = enumerate_usb_receivers(match_, ec);
    if (ec) {
        return {};
    }
    for (UsbReceiverInfo& info : receivers) {
        if (!info.tty.empty()) {
            last_ = std::move(info);
            return last_.tty;
        }
    }
    // Present without a tty (cdc_acm not bound yet, or unbound) counts as absent: retry later.
    ec = make_error_code(Errc::DeviceNotFound);
    return {};
}

std::string UsbLocator::describe() const {
    std::array<char, 8> hex{};
    std::snprintf(hex.data(), hex.size(), "%04x", static_cast<unsigned>(match_.vendor_id));
    std::string out = "usb " + std::string(hex.data()) + ":";
    for (std::size_t i = 0; i < match_.product_ids.size(); ++i) {
        std::snprintf(hex.data(), hex.size(), "%04x", static_cast<unsigned>(match_.product_ids[i]));
        out += (i == 0 ? "" : ",") + std::string(hex.data());
    }
    if (match_.product_ids.empty()) {
        out += "(no product id)";
    }
    if (!match_.serial.empty()) {
        out += " serial " + match_.serial;
    }
    return out;
}

bool UsbLocator::enable_hotplug(std::function<void()> on_arrival, std::error_code& ec) {
    ec.clear();
    if (libusb_has_capability(LIBUSB_CAP_HAS_HOTPLUG) == 0) {
        return false;
    }
    impl_->shutdown();  // a second call replaces the first registration
    impl_->stop.store(false);

    ContextPtr ctx = make_context(ec);
    if (!ctx) {
        return false;
    }
    // Set up what the callback reads before it can run.
    impl_->on_arrival = std::move(on_arrival);
    impl_->product_ids = match_.product_ids;
    const int rc = libusb_hotplug_register_callback(ctx.get(),
                                                    LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED,
                                                    LIBUSB_HOTPLUG_NO_FLAGS,
                                                    match_.vendor_id,
                                                    LIBUSB_HOTPLUG_MATCH_ANY,
                                                    LIBUSB_HOTPLUG_MATCH_ANY,
                                                    &Impl::on_event,
                                                    impl_.get(),
                                                    &impl_->handle);
    if (rc != LIBUSB_SUCCESS) {
        ec = usb_error(rc);
        impl_->on_arrival = nullptr;
        return false;
    }
    impl_->ctx = std::move(ctx);
    impl_->registered = true;
    try {
        impl_->thread = std::thread([impl = impl_.get()] { impl->run(); });
    } catch (const std::system_error& e) {
        ec = e.code();
        impl_->shutdown();
        return false;
    }
    return true;
}

}  // namespace zstar::driver
