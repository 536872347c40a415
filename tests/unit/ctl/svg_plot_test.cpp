// The SVG writer: structure, one polyline per stroke, scale bar, and where a known path lands.
#include "svg_plot.hpp"

#include <cmath>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "format.hpp"

namespace zstar::ctl {
namespace {

std::size_t count(const std::string& text, const std::string& what) {
    std::size_t n = 0;
    for (std::size_t pos = text.find(what); pos != std::string::npos;
         pos = text.find(what, pos + what.size())) {
        ++n;
    }
    return n;
}

/// Well-formedness of the subset of XML the writer emits: one root, balanced tags, attributes
/// quoted, no raw '<' or '&' in text. Returns an empty string or the first problem.
std::string xml_problem(const std::string& doc) {
    std::vector<std::string> stack;
    std::size_t pos = 0;
    int roots = 0;
    if (doc.rfind("<?xml ", 0) == 0) {
        pos = doc.find("?>") + 2;
    }
    while (pos < doc.size()) {
        const std::size_t lt = doc.find('<', pos);
        const std::string text = doc.substr(pos, (lt == std::string::npos ? doc.size() : lt) - pos);
        for (std::size_t amp = text.find('&'); amp != std::string::npos;
             amp = text.find('&', amp + 1)) {
            if (!std::regex_search(text.substr(amp), std::regex("^&(amp|lt|gt|quot|apos);"))) {
                return "raw & in text";
            }
        }
        if (lt == std::string::npos) {
            break;
        }
        const std::size_t gt = doc.find('>', lt);
        if (gt == std::string::npos) {
            return "unterminated tag";
        }
        const std::string tag = doc.substr(lt + 1, gt - lt - 1);
        if (tag.empty() || tag.find('<') != std::string::npos) {
            return "bad tag: " + tag;
        }
        if (tag[0] == '/') {
            if (stack.empty() || stack.back() != tag.substr(1)) {
                return "unbalanced </" + tag.substr(1) + ">";
            }
            stack.pop_back();
        } else {
            const bool self_closing = tag.back() == '/';
            const std::string name = tag.substr(0, tag.find_first_of(" /"));
            static const std::regex kAttrs(
                R"(^[A-Za-z][\w:-]*(\s+[A-Za-z][\w:-]*="[^"<]*")*\s*/?$)");
            if (!std::regex_match(tag, kAttrs)) {
                return "bad attributes: <" + tag + ">";
            }
            if (stack.empty()) {
                ++roots;
            }
            if (!self_closing) {
                stack.push_back(name);
            }
        }
        pos = gt + 1;
    }
    if (!stack.empty()) {
        return "unclosed <" + stack.back() + ">";
    }
    return roots == 1 ? "" : "not exactly one root element";
}

/// The "points" of the polyline with data-stroke="n", as numbers.
std::vector<std::array<double, 2>> points_of(const std::string& svg, unsigned n) {
    const std::regex re("<polyline class=\"stroke\" data-stroke=\"" + std::to_string(n) +
                        "\"[^>]* points=\"([^\"]*)\"");
    std::smatch m;
    std::vector<std::array<double, 2>> pts;
    if (!std::regex_search(svg, m, re)) {
        return pts;
    }
    std::istringstream in(m[1].str());
    std::string pair;
    while (in >> pair) {
        const auto comma = pair.find(',');
        pts.push_back({std::stod(pair.substr(0, comma)), std::stod(pair.substr(comma + 1))});
    }
    return pts;
}

proto::Stroke stroke_with_path(std::uint32_t n, std::vector<std::array<double, 3>> xyz_m) {
    proto::Stroke s;
    s.stroke = n;
    s.displacement = xyz_m.back();
    s.distance = std::hypot(xyz_m.back()[0], xyz_m.back()[1]);
    std::vector<proto::PathPoint> path;
    double t = 10.0;
    for (const auto& p : xyz_m) {
        path.push_back({t, p});
        t += 1.0 / 120.0;
    }
    s.path = path;
    return s;
}

TEST(SvgPlotTest, OnePolylinePerStrokeScaleBarAndWellFormed) {
    std::vector<PlotStroke> strokes;
    strokes.push_back(
        plot_stroke_from(stroke_with_path(3, {{0, 0, 0}, {0.001, 0.01, 0}, {0.002, 0.03, 0}})));
    strokes.push_back(
        plot_stroke_from(stroke_with_path(4, {{0, 0, 0}, {-0.01, 0.005, 0}, {-0.02, 0.02, 0}})));
    proto::Stroke no_path;  // a STROKE without "path": drawn as the straight displacement
    no_path.stroke = 5;
    no_path.displacement = {0.01, -0.01, 0};
    no_path.distance = std::hypot(0.01, 0.01);
    strokes.push_back(plot_stroke_from(no_path));

    const std::string svg = render_svg(strokes, compute_layout(strokes), "A & B <test>");
    EXPECT_EQ(xml_problem(svg), "") << svg;
    EXPECT_EQ(count(svg, "<polyline class=\"stroke\""), 3U);
    EXPECT_NE(svg.find("<g id=\"scale-bar\""), std::string::npos);
    EXPECT_NE(svg.find(">1 cm</text>"), std::string::npos) << svg;
    EXPECT_NE(svg.find("stroke 3: 3.01 cm"), std::string::npos);
    EXPECT_NE(svg.find("stroke 5: 1.41 cm"), std::string::npos);
    EXPECT_NE(svg.find("A &amp; B &lt;test&gt;"), std::string::npos);
    EXPECT_NE(svg.find("(cm)</text>"), std::string::npos);
    EXPECT_EQ(points_of(svg, 5).size(), 2U);
}

TEST(SvgPlotTest, KnownPathLandsWhereTheLayoutSaysWithEqualAspect) {
    // A path that does not start at the origin: it is drawn from the origin.
    const std::vector<PlotStroke> strokes = {
        plot_stroke_from(stroke_with_path(7, {{0.5, 0.5, 0}, {0.51, 0.5, 0}, {0.51, 0.53, 0}}))};
    ASSERT_EQ(strokes[0].xy_cm.size(), 3U);
    EXPECT_NEAR(strokes[0].xy_cm[2][0], 1.0, 1e-9);
    EXPECT_NEAR(strokes[0].xy_cm[2][1], 3.0, 1e-9);

    const PlotLayout l = compute_layout(strokes);
    EXPECT_LE(l.x_min, -0.0);
    EXPECT_GE(l.x_max, 1.0);
    EXPECT_LE(l.y_min, 0.0);
    EXPECT_GE(l.y_max, 3.0);
    const std::string svg = render_svg(strokes, l, "t");
    const auto pts = points_of(svg, 7);
    ASSERT_EQ(pts.size(), 3U);
    // Start at the origin marker.
    EXPECT_NEAR(pts[0][0], l.px(0), 0.01);
    EXPECT_NEAR(pts[0][1], l.py(0), 0.01);
    EXPECT_NE(svg.find("<circle id=\"origin\" cx=\"" + fixed(l.px(0), 2)), std::string::npos);
    // 1 cm right: same pixel y; then 3 cm up: y decreases by three times what 1 cm in x took.
    const double one_cm = pts[1][0] - pts[0][0];
    EXPECT_GT(one_cm, 10.0);
    EXPECT_NEAR(pts[1][1], pts[0][1], 0.01);
    EXPECT_NEAR(pts[2][0], pts[1][0], 0.01);
    EXPECT_NEAR(pts[1][1] - pts[2][1], 3.0 * one_cm, 0.02);
    EXPECT_NEAR(one_cm, l.px_per_cm, 0.01);
}

}  // namespace
}  // namespace zstar::ctl
