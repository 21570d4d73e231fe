#include <osgClouds/reference/Numerics>

#include <algorithm>
#include <array>
#include <cmath>

namespace osgClouds
{
namespace
{
constexpr int kGaussOrder = 20;

struct GaussLegendre
{
    std::array<double, kGaussOrder> x{};
    std::array<double, kGaussOrder> w{};

    GaussLegendre()
    {
        // Roots of P_n by Newton's method from Tricomi's initial guess; weights 2 / ((1-x^2) P_n'^2).
        const int n = kGaussOrder;
        for (int i = 0; i < n; ++i)
        {
            double r = std::cos(M_PI * (i + 0.75) / (n + 0.5));
            double dp = 0.0;
            for (int iter = 0; iter < 100; ++iter)
            {
                double p0 = 1.0, p1 = r;
                for (int k = 2; k <= n; ++k)
                {
                    double p2 = ((2.0 * k - 1.0) * r * p1 - (k - 1.0) * p0) / k;
                    p0 = p1;
                    p1 = p2;
                }
                dp = n * (r * p1 - p0) / (r * r - 1.0);
                double step = p1 / dp;
                r -= step;
                if (std::fabs(step) < 1e-16)
                    break;
            }
            x[i] = r;
            w[i] = 2.0 / ((1.0 - r * r) * dp * dp);
        }
    }

    double panel(const std::function<double(double)>& f, double a, double b) const
    {
        double half = 0.5 * (b - a), mid = 0.5 * (a + b), s = 0.0;
        for (int i = 0; i < kGaussOrder; ++i)
            s += w[i] * f(mid + half * x[i]);
        return s * half;
    }
};

const GaussLegendre& gaussLegendre()
{
    static const GaussLegendre gl;
    return gl;
}

// Series for P(a, x) (x < a + 1) and Lentz's continued fraction for Q(a, x) otherwise.
double gammaPSeries(double a, double x)
{
    double sum = 1.0 / a, term = sum;
    for (int n = 1; n < 10000; ++n)
    {
        term *= x / (a + n);
        sum += term;
        if (std::fabs(term) < std::fabs(sum) * 1e-16)
            break;
    }
    return sum * std::exp(-x + a * std::log(x) - std::lgamma(a));
}

double gammaQContinuedFraction(double a, double x)
{
    const double tiny = 1e-300;
    double b = x + 1.0 - a, c = 1.0 / tiny, d = 1.0 / b, h = d;
    for (int i = 1; i < 10000; ++i)
    {
        double an = -i * (i - a);
        b += 2.0;
        d = an * d + b;
        if (std::fabs(d) < tiny)
            d = tiny;
        c = b + an / c;
        if (std::fabs(c) < tiny)
            c = tiny;
        d = 1.0 / d;
        double delta = d * c;
        h *= delta;
        if (std::fabs(delta - 1.0) < 1e-16)
            break;
    }
    return std::exp(-x + a * std::log(x) - std::lgamma(a)) * h;
}
} // namespace

double integrateOverCos(const std::function<double(double)>& f)
{
    // Panels [1 - 2^-(m-1), 1 - 2^-m] toward c = 1, mirrored toward c = -1, plus the tiny end
    // panels [1 - 2^-60, 1]: 122 panels of 20 nodes.
    const GaussLegendre& gl = gaussLegendre();
    double sum = 0.0;
    double lo = 0.0;
    for (int m = 1; m <= 60; ++m)
    {
        double hi = 1.0 - std::ldexp(1.0, -m);
        sum += gl.panel(f, lo, hi) + gl.panel(f, -hi, -lo);
        lo = hi;
    }
    sum += gl.panel(f, lo, 1.0) + gl.panel(f, -1.0, -lo);
    return sum;
}

double integrateOverSphere(const std::function<double(double)>& p)
{
    return 2.0 * M_PI * integrateOverCos(p);
}

double regularizedGammaQ(double a, double x)
{
    if (!(a > 0.0) || !(x >= 0.0))
        return std::nan("");
    if (x == 0.0)
        return 1.0;
    if (x < a + 1.0)
        return 1.0 - gammaPSeries(a, x);
    return gammaQContinuedFraction(a, x);
}

ChiSquareResult chiSquareTest(const std::vector<std::size_t>& counts,
                              const std::vector<double>& expectedProbability)
{
    ChiSquareResult r;
    if (counts.size() != expectedProbability.size() || counts.empty())
    {
        r.pValue = std::nan("");
        return r;
    }
    double n = 0.0;
    for (std::size_t c : counts)
        n += double(c);

    // Pool adjacent bins until each expected count is at least 5 (the usual validity rule).
    std::vector<double> obs, expect;
    double o = 0.0, e = 0.0;
    for (std::size_t i = 0; i < counts.size(); ++i)
    {
        o += double(counts[i]);
        e += expectedProbability[i] * n;
        if (e >= 5.0)
        {
            obs.push_back(o);
            expect.push_back(e);
            o = e = 0.0;
        }
    }
    if (e > 0.0 || o > 0.0)
    {
        if (expect.empty())
        {
            obs.push_back(o);
            expect.push_back(e);
        }
        else
        {
            obs.back() += o;
            expect.back() += e;
        }
    }
    for (std::size_t i = 0; i < obs.size(); ++i)
    {
        if (expect[i] > 0.0)
            r.chi2 += (obs[i] - expect[i]) * (obs[i] - expect[i]) / expect[i];
        else if (obs[i] > 0.0)
            r.chi2 = INFINITY; // counts where the expectation says none can fall
    }
    r.dof = int(obs.size()) - 1;
    r.pValue = r.dof > 0 ? regularizedGammaQ(0.5 * r.dof, 0.5 * r.chi2) : 1.0;
    if (std::isinf(r.chi2))
        r.pValue = 0.0;
    return r;
}

KsResult ksTest(std::vector<double> samples, const std::function<double(double)>& cdf)
{
    KsResult r;
    if (samples.empty())
        return r;
    std::sort(samples.begin(), samples.end());
    const double n = double(samples.size());
    for (std::size_t i = 0; i < samples.size(); ++i)
    {
        double f = cdf(samples[i]);
        r.d = std::max({r.d, f - double(i) / n, double(i + 1) / n - f});
    }
    // Kolmogorov's limiting distribution with Stephens' (1970) correction for finite n.
    double sn = std::sqrt(n);
    double lambda = (sn + 0.12 + 0.11 / sn) * r.d;
    double q = 0.0;
    for (int j = 1; j <= 100; ++j)
    {
        double t = 2.0 * ((j & 1) ? 1.0 : -1.0) * std::exp(-2.0 * j * j * lambda * lambda);
        q += t;
        if (std::fabs(t) < 1e-12)
            break;
    }
    r.pValue = lambda < 0.2 ? 1.0 : std::clamp(q, 0.0, 1.0);
    return r;
}
} // namespace osgClouds
