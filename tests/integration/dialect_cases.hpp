// The receiver dialects the integration tests go through, in one table: dialect_pty_test.cpp
// reads each with the matching driver configuration, probe_test.cpp lets `zstarctl probe --yes`
// find it and write the configuration. One table, so that a dialect added to the fake is tested
// both ways.
#pragma once

#include <functional>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "zstar/driver/receiver_config.hpp"
#include "zstar/fake/stick_emulator.hpp"

namespace zstar::test {

struct DialectCase {
    std::string name;
    fake::Dialect dialect;                ///< what the fake speaks
    driver::ReceiverConfig config;        ///< the driver configuration that reads it right
    std::vector<std::string> probe_keys;  ///< the lines `probe --yes` writes for it
    /// false: `probe --yes` cannot learn it (button bits need someone pressing the buttons;
    /// ProbeTest.ButtonsPressedInTurnGiveTheirStatusBits covers that with a pressing fake).
    bool probed_unattended = true;
};

/// Every case, the default dialect first. At least six non-default ones, two of them with two or
/// more non-default choices at once (issue 11). A case whose `config` sets mode16 is one whose
/// difference only shows in 16-bit mode (the `r` reply, the sample byte order).
inline std::vector<DialectCase> dialect_cases() {
    std::vector<DialectCase> out;
    using Setup = std::function<void(fake::Dialect&, driver::ReceiverConfig&)>;
    auto add = [&out](std::string name, std::vector<std::string> keys, const Setup& setup) {
        DialectCase c{std::move(name), {}, {}, std::move(keys)};
        setup(c.dialect, c.config);
        out.push_back(std::move(c));
    };
    add("default", {}, [](fake::Dialect&, driver::ReceiverConfig&) {});
    add("capital_z_16bit", {}, [](fake::Dialect& d, driver::ReceiverConfig& c) {
        d.r_reply = 'Z';
        c.mode16 = true;
        c.r_replies = "Z";
    });
    add("ascii_index", {"index_encoding = ascii"}, [](fake::Dialect& d, driver::ReceiverConfig& c) {
        d.ascii_index = true;
        c.index_encoding = driver::IndexEncoding::Ascii;
    });
    add("mask_lsb_first",
        {"mask_msb_first = false"},
        [](fake::Dialect& d, driver::ReceiverConfig& c) {
            d.mask_lsb_first = true;
            c.mask_msb_first = false;
        });
    add("sample_lsb_first_16bit",
        {"sample_msb_first = false"},
        [](fake::Dialect& d, driver::ReceiverConfig& c) {
            d.sample_lsb_first = true;
            c.mode16 = true;
            c.sample_msb_first = false;
        });
    add("button_bits_567",
        {"button_bits = 5 6 7"},
        [](fake::Dialect& d, driver::ReceiverConfig& c) {
            d.button_bits = {5, 6, 7};
            c.button_bits = {5, 6, 7};
        });
    out.back().probed_unattended = false;
    add("ascii_index_and_mask_lsb_first",
        {"index_encoding = ascii", "mask_msb_first = false"},
        [](fake::Dialect& d, driver::ReceiverConfig& c) {
            d.ascii_index = true;
            d.mask_lsb_first = true;
            c.index_encoding = driver::IndexEncoding::Ascii;
            c.mask_msb_first = false;
        });
    add("capital_z_sample_lsb_mask_lsb_16bit",
        {"sample_msb_first = false", "mask_msb_first = false"},
        [](fake::Dialect& d, driver::ReceiverConfig& c) {
            d.r_reply = 'Z';
            d.sample_lsb_first = true;
            d.mask_lsb_first = true;
            c.mode16 = true;
            c.sample_msb_first = false;
            c.mask_msb_first = false;
        });
    add("capital_z_sample_lsb_buttons_743_16bit",
        {"sample_msb_first = false", "button_bits = 7 4 3"},
        [](fake::Dialect& d, driver::ReceiverConfig& c) {
            d.r_reply = 'Z';
            d.sample_lsb_first = true;
            d.button_bits = {7, 4, 3};
            c.mode16 = true;
            c.sample_msb_first = false;
            c.button_bits = {7, 4, 3};
        });
    out.back().probed_unattended = false;
    return out;
}

/// The cases `pred` keeps, for ::testing::ValuesIn.
inline std::vector<DialectCase> dialect_cases_where(
    const std::function<bool(const DialectCase&)>& pred) {
    std::vector<DialectCase> out;
    for (DialectCase& c : dialect_cases()) {
        if (pred(c)) {
            out.push_back(std::move(c));
        }
    }
    return out;
}

/// The case's name, not its bytes, in test output and ctest's test names.
inline void PrintTo(const DialectCase& c, std::ostream* os) {
    *os << c.name;
}

}  // namespace zstar::test
