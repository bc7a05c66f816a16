# Output sink suites (file, hid, net, usb, display).
